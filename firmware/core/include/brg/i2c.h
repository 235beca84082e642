/* The I2C master a board gives the bridge, and the portable bus recovery.
 *
 * Transfers are asynchronous so the main loop (and with it the trigger link)
 * never waits on the bus: start() begins one transfer (START, address, all
 * bytes one way, STOP), poll() advances it without blocking and says how it
 * ended.  The bridge bounds every transfer with its own deadline and calls
 * abort() when it passes (a target stretching the clock for ever, a bus that
 * never goes idle): abort() returns at once with the peripheral reset.
 *
 * Bus recovery (NXP UM10204 section 3.1.16, "bus clear"): a target that was
 * cut off mid-byte (a reset of the bridge, a glitch) may hold SDA low for ever.
 * The master takes SCL and SDA as open-drain GPIO, clocks SCL up to nine times
 * until the target releases SDA, then sends a STOP. */
#ifndef BRG_I2C_H
#define BRG_I2C_H
#include <stdbool.h>
#include <stdint.h>

enum brg_i2c_result {
    BRG_I2C_BUSY = 0,        /* still running */
    BRG_I2C_DONE,            /* every byte acknowledged (written) or received */
    BRG_I2C_NAK_ADDRESS,     /* nobody acknowledged the address */
    BRG_I2C_NAK_DATA,        /* the target refused a data byte */
    BRG_I2C_BUS_ERROR,       /* misplaced START/STOP or lost arbitration */
};

struct brg_i2c_transfer {
    uint8_t address; /* 7-bit */
    bool read;
    uint8_t *data;   /* written from (write) or received into (read) */
    uint16_t len;    /* 1.. bytes */
};

/* Pins as open-drain GPIO for the recovery: high = released. */
struct brg_i2c_pins {
    void *ctx;
    void (*take)(void *ctx, bool gpio); /* true: GPIO, both released; false: back to the master */
    void (*scl)(void *ctx, bool high);
    void (*sda)(void *ctx, bool high);
    bool (*scl_read)(void *ctx);
    bool (*sda_read)(void *ctx);
    void (*half_bit)(void *ctx); /* waits half an SCL period */
};

struct brg_i2c_master {
    void *ctx;
    uint16_t khz; /* bus speed: 100 or 400 */
    void (*start)(void *ctx, const struct brg_i2c_transfer *t);
    enum brg_i2c_result (*poll)(void *ctx);
    void (*abort)(void *ctx);
    struct brg_i2c_pins pins;
};

#define BRG_RECOVERY_CLOCKS 9u
/* Half-bit waits a target may hold SCL low (clock stretching) during the
 * recovery before the master gives up on that clock. */
#define BRG_RECOVERY_STRETCH_HALF_BITS 200u

struct brg_recovery {
    uint8_t clocks; /* SCL pulses given before SDA read high (0..9) */
    bool released;  /* SDA and SCL high after the STOP: the bus is free */
};

struct brg_recovery brg_i2c_recover(const struct brg_i2c_pins *p);

/* Deadline for one transfer of len bytes at khz: twice its nominal time
 * (address + bytes, 9 clocks each) plus BRG_STRETCH_ALLOWANCE_US for a target
 * that stretches the clock while it works. */
#define BRG_STRETCH_ALLOWANCE_US 10000u
uint32_t brg_i2c_transfer_timeout_us(uint16_t len, uint16_t khz);

#endif
