/* Simulated I2C bus (see sim_i2c.h). */
#include "sim_i2c.h"

#include <stddef.h>

void sim_i2c_init(struct sim_i2c_bus *bus, const struct sim_i2c_target *target, uint16_t khz,
                  uint64_t (*now_us)(void))
{
    *bus = (struct sim_i2c_bus){.target = target, .khz = khz, .now_us = now_us,
                                .scl_level = true};
}

void sim_i2c_stick_sda(struct sim_i2c_bus *bus, uint8_t clocks)
{
    bus->fault.stuck_sda_clocks = clocks;
    bus->stuck_clocks_seen = 0;
}

static bool sda_stuck(const struct sim_i2c_bus *bus)
{
    return bus->fault.stuck_sda_clocks != 0u &&
           (bus->fault.stuck_sda_clocks == SIM_I2C_STUCK_FOREVER ||
            bus->stuck_clocks_seen < bus->fault.stuck_sda_clocks);
}

/* Runs the transfer through the target at once; returns how it ends. */
static enum brg_i2c_result exchange(struct sim_i2c_bus *bus, const struct brg_i2c_transfer *t)
{
    const struct sim_i2c_target *tg = bus->target;
    if (bus->fault.bus_error) {
        bus->fault.bus_error = false;
        return BRG_I2C_BUS_ERROR;
    }
    if (bus->fault.absent || !tg->address(tg->ctx, t->read)) return BRG_I2C_NAK_ADDRESS;
    enum brg_i2c_result result = BRG_I2C_DONE;
    for (uint16_t i = 0; i < t->len; i++) {
        bus->bytes++;
        if (t->read) {
            t->data[i] = tg->read(tg->ctx);
            continue;
        }
        const bool refused = bus->fault.nak_data_at == i + 1u;
        if (refused) bus->fault.nak_data_at = 0;
        if (!tg->write(tg->ctx, t->data[i]) || refused) {
            result = BRG_I2C_NAK_DATA;
            break;
        }
    }
    tg->stop(tg->ctx);
    return result;
}

static void start(void *ctx, const struct brg_i2c_transfer *t)
{
    struct sim_i2c_bus *bus = ctx;
    bus->transfers++;
    bus->active = true;
    if (sda_stuck(bus)) { /* START never completes: the master waits for an idle bus */
        bus->result = BRG_I2C_BUSY;
        bus->done_at_us = UINT64_MAX;
        return;
    }
    bus->result = exchange(bus, t);
    const uint32_t bytes = bus->result == BRG_I2C_NAK_ADDRESS ? 1u : (uint32_t)t->len + 1u;
    const uint32_t khz = bus->khz ? bus->khz : 100u;
    bus->done_at_us = bus->now_us() + bytes * 9000u / khz + bytes * bus->fault.stretch_us;
}

static enum brg_i2c_result poll(void *ctx)
{
    struct sim_i2c_bus *bus = ctx;
    if (!bus->active || bus->now_us() < bus->done_at_us) return BRG_I2C_BUSY;
    bus->active = false;
    return bus->result;
}

static void abort_transfer(void *ctx)
{
    struct sim_i2c_bus *bus = ctx;
    bus->aborts++;
    bus->active = false;
}

static void take(void *ctx, bool gpio)
{
    struct sim_i2c_bus *bus = ctx;
    bus->gpio = gpio;
    if (gpio) bus->recoveries_seen++;
    bus->scl_level = true;
}

static void scl(void *ctx, bool high)
{
    struct sim_i2c_bus *bus = ctx;
    if (!bus->gpio) return;
    if (high && !bus->scl_level) { /* a rising edge clocks the stuck target on */
        bus->scl_pulses++;
        if (bus->stuck_clocks_seen < 255u) bus->stuck_clocks_seen++;
        if (!sda_stuck(bus)) sim_i2c_stick_sda(bus, 0);
    }
    bus->scl_level = high;
}

static void sda(void *ctx, bool high)
{
    (void)ctx;
    (void)high;
}

static bool scl_read(void *ctx)
{
    const struct sim_i2c_bus *bus = ctx;
    return bus->scl_level;
}

static bool sda_read(void *ctx)
{
    return !sda_stuck(ctx);
}

static void half_bit(void *ctx) { (void)ctx; }

struct brg_i2c_master sim_i2c_master(struct sim_i2c_bus *bus)
{
    return (struct brg_i2c_master){
        .ctx = bus, .khz = bus->khz, .start = start, .poll = poll, .abort = abort_transfer,
        .pins = {.ctx = bus, .take = take, .scl = scl, .sda = sda, .scl_read = scl_read,
                 .sda_read = sda_read, .half_bit = half_bit}};
}
