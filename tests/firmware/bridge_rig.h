/* A bridge on the host for the tests: the core state machine, a serial port
 * made of two buffers, the posix board's simulated I2C bus and DLPC350, and a
 * simulated clock that only moves when the test says so. */
#ifndef BRIDGE_RIG_H
#define BRIDGE_RIG_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "brg/bridge.h"
#include "sim_dlpc350.h"
#include "sim_i2c.h"

struct answer {
    uint8_t type;
    uint8_t payload[BRG_MAX_PAYLOAD];
    uint16_t len;
    uint64_t took_us; /* simulated time from sending to the whole answer */
};

struct rig {
    uint64_t now_us;
    uint8_t in[4096];
    size_t in_len, in_pos;
    uint8_t out[8192];
    size_t out_len, out_read, tx_room;
    struct sim_dlpc350 dlpc;
    struct sim_i2c_bus bus;
    struct brg_i2c_master i2c;
    struct brg_serial serial;
    struct brg_bridge bridge;
    struct brg_rx host; /* parses what the bridge sends */
    uint8_t seq;
    void (*tick)(void); /* called each 10 µs step: a bus model's progress */
};

extern struct rig rig;

/* A fresh bridge; the controller's flash: image 0 three 8-bit patterns,
 * image 1 24 1-bit planes. */
void rig_reset(uint16_t khz);
/* The bridge again, now driving another I2C master (its target: rig.dlpc.target). */
void rig_use_master(const struct brg_i2c_master *master);
void rig_send_frame(uint8_t type, const uint8_t *payload, size_t len);
void rig_send_bytes(const uint8_t *bytes, size_t len);
/* Polls the bridge, 10 µs of simulated time a step, until one whole answer
 * frame came out (fails the test after max_us). */
struct answer rig_answer(uint64_t max_us);
/* One DLPC350 command (reply wanted); returns the bridge's answer. */
struct answer rig_command(uint16_t cmd, const uint8_t *data, size_t len, bool read);
/* A REPLY that is an acknowledgement (no NACK) of the last command. */
void rig_assert_ack(const struct answer *a);
/* The one data byte of a read's REPLY. */
uint8_t rig_read_byte(uint16_t cmd);

#endif
