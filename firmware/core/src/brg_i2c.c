/* Portable part of the bridge's I2C layer: bus recovery and transfer deadlines. */
#include "brg/i2c.h"

/* SCL released: wait while a target stretches it, a bounded number of half bits. */
static bool scl_rises(const struct brg_i2c_pins *p)
{
    for (unsigned i = 0; i < BRG_RECOVERY_STRETCH_HALF_BITS; i++) {
        if (p->scl_read(p->ctx)) return true;
        p->half_bit(p->ctx);
    }
    return p->scl_read(p->ctx);
}

struct brg_recovery brg_i2c_recover(const struct brg_i2c_pins *p)
{
    struct brg_recovery r = {0, false};
    p->take(p->ctx, true);
    p->sda(p->ctx, true);
    p->scl(p->ctx, true);
    p->half_bit(p->ctx);
    /* A target holding SDA low is mid-byte: each clock moves it one bit on, and
     * within nine it reaches an (N)ACK slot where it lets go. */
    while (r.clocks < BRG_RECOVERY_CLOCKS && !p->sda_read(p->ctx)) {
        p->scl(p->ctx, false);
        p->half_bit(p->ctx);
        p->scl(p->ctx, true);
        (void)scl_rises(p);
        p->half_bit(p->ctx);
        r.clocks++;
    }
    /* STOP: SDA rises while SCL is high. */
    p->scl(p->ctx, false);
    p->half_bit(p->ctx);
    p->sda(p->ctx, false);
    p->half_bit(p->ctx);
    p->scl(p->ctx, true);
    const bool scl_high = scl_rises(p);
    p->half_bit(p->ctx);
    p->sda(p->ctx, true);
    p->half_bit(p->ctx);
    r.released = scl_high && p->scl_read(p->ctx) && p->sda_read(p->ctx);
    p->take(p->ctx, false);
    return r;
}

uint32_t brg_i2c_transfer_timeout_us(uint16_t len, uint16_t khz)
{
    const uint32_t clocks = 9u * ((uint32_t)len + 1u);
    const uint32_t nominal_us = clocks * 1000u / (khz ? khz : 100u);
    return 2u * nominal_us + BRG_STRETCH_ALLOWANCE_US;
}
