/* A simulated I2C bus for the posix board and the host tests: the master the
 * bridge drives (struct brg_i2c_master, pins included) and one target behind
 * it, with injectable faults.
 *
 * Bytes reach the target when a transfer starts; the master reports the end
 * only once the bus time has passed (9 clocks a byte at the bus speed, plus
 * the target's clock stretching), so the bridge's deadlines act as on a real
 * bus.  A stuck SDA makes every transfer hang (the master never sees the bus
 * idle) until the recovery has clocked SCL often enough. */
#ifndef SIM_I2C_H
#define SIM_I2C_H
#include <stdbool.h>
#include <stdint.h>

#include "brg/i2c.h"

/* What a target does on the wire, byte by byte (true = ACK). */
struct sim_i2c_target {
    void *ctx;
    bool (*address)(void *ctx, bool read);
    bool (*write)(void *ctx, uint8_t byte);
    uint8_t (*read)(void *ctx);
    void (*stop)(void *ctx);
};

#define SIM_I2C_STUCK_FOREVER 255u

struct sim_i2c_faults {
    bool absent;              /* nobody ACKs the address (controller off or unplugged) */
    uint16_t nak_data_at;     /* one-shot: the target NAKs the nth data byte written */
    uint32_t stretch_us;      /* the target holds SCL low this long on every byte */
    uint8_t stuck_sda_clocks; /* SDA held low until this many SCL pulses (255: for ever) */
    bool bus_error;           /* one-shot: the next transfer ends with a bus error */
};

struct sim_i2c_bus {
    const struct sim_i2c_target *target;
    uint16_t khz;
    uint64_t (*now_us)(void);
    struct sim_i2c_faults fault;
    /* the transfer under way */
    bool active;
    enum brg_i2c_result result;
    uint64_t done_at_us;
    /* recovery pins */
    bool gpio, scl_level;
    uint8_t stuck_clocks_seen;
    /* what happened */
    uint32_t transfers, bytes, aborts, scl_pulses, recoveries_seen;
};

void sim_i2c_init(struct sim_i2c_bus *bus, const struct sim_i2c_target *target, uint16_t khz,
                  uint64_t (*now_us)(void));
/* From now on SDA is held low until `clocks` SCL pulses (255: for ever; 0: released). */
void sim_i2c_stick_sda(struct sim_i2c_bus *bus, uint8_t clocks);
/* The master interface of this bus, for brg_bridge_init. */
struct brg_i2c_master sim_i2c_master(struct sim_i2c_bus *bus);

#endif
