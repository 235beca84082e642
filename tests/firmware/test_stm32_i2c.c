/* The STM32 I2C1 driver (firmware/board/stm32f4/i2c1.c) on the host, against
 * a model of the STM32F4 I2C peripheral (RM0090 section 27: SB/ADDR/TXE/BTF/
 * RXNE and their clearing sequences, ACK and POS, START/STOP, AF/ARLO, SWRST)
 * and of GPIOB for the bus recovery (stm32_i2c_model.c), with a target behind
 * it that can NAK, stretch the clock, hold SDA low or lose arbitration.  Then
 * the bridge core on top of the driver, with the simulated DLPC350 as the
 * target: the whole STM32 path of a command.  And the QEMU case: every
 * register reads 0. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "board_stm32f4.h"
#include "bridge_rig.h"
#include "regs.h"
#include "stm32_i2c_model.h"

/* A recording target for the driver-level tests. */
static struct {
    uint8_t written[64];
    unsigned n_written, n_read, addressed, stopped;
    bool refuse_address;
} tg;

static bool tg_address(void *c, bool read)
{
    (void)c;
    (void)read;
    tg.addressed++;
    return !tg.refuse_address;
}
static bool tg_write(void *c, uint8_t b)
{
    (void)c;
    if (tg.n_written < sizeof tg.written) tg.written[tg.n_written] = b;
    tg.n_written++;
    return true;
}
static uint8_t tg_read(void *c)
{
    (void)c;
    return (uint8_t)(0xA0u + tg.n_read++);
}
static void tg_stop(void *c)
{
    (void)c;
    tg.stopped++;
}
static const struct sim_i2c_target recording_target = {NULL, tg_address, tg_write, tg_read,
                                                       tg_stop};

uint64_t board_time_us(void) { return rig.now_us++; }

/* -------------------------------------------------------- driver-level tests */
static enum brg_i2c_result transfer(bool read, uint8_t *data, uint16_t len, unsigned max_ticks)
{
    const struct brg_i2c_transfer t = {DLPC350_I2C_ADDRESS, read, data, len};
    i2c1_master.start(NULL, &t);
    for (unsigned i = 0; i < max_ticks; i++) {
        const enum brg_i2c_result r = i2c1_master.poll(NULL);
        if (r != BRG_I2C_BUSY) {
            for (unsigned k = 0; k < 4u; k++) model_tick(); /* let the STOP go out */
            return r;
        }
        model_tick();
    }
    return BRG_I2C_BUSY;
}

static int driver_setup(void **state)
{
    (void)state;
    memset(&tg, 0, sizeof tg);
    model_reset(&recording_target);
    i2c1_init();
    return 0;
}

static void test_init_programs_the_bus_speed_and_pins(void **state)
{
    (void)state;
    assert_int_equal(model.cr2, 42); /* APB1 MHz */
#if TRG_I2C_KHZ == 400u
    assert_int_equal(model.ccr, I2C_CCR_FS | 35u); /* fast mode: 42 MHz / (3 x 400 kHz) */
    assert_int_equal(model.trise, 13);             /* 300 ns rise time */
#else
    assert_int_equal(model.ccr, 210);  /* standard mode: 42 MHz / (2 x 100 kHz) */
    assert_int_equal(model.trise, 43); /* 1000 ns rise time */
#endif
    assert_int_equal(model.cr1 & I2C_CR1_PE, I2C_CR1_PE);
    assert_int_equal((model.moder >> 12) & 0xFu, 0xAu); /* PB6/PB7 alternate function */
}

static void test_write_sends_every_byte_then_stops(void **state)
{
    (void)state;
    uint8_t data[5] = {0xE9, 1, 2, 3, 4};
    assert_int_equal(transfer(false, data, sizeof data, 1000), BRG_I2C_DONE);
    assert_int_equal(tg.n_written, 5);
    assert_memory_equal(tg.written, data, 5);
    assert_int_equal(model.starts, 1);
    assert_int_equal(model.stops, 1);
    assert_int_equal(tg.stopped, 1);
}

static void check_read(uint16_t n)
{
    driver_setup(NULL);
    uint8_t data[32] = {0};
    assert_int_equal(transfer(true, data, n, 2000), BRG_I2C_DONE);
    for (uint16_t i = 0; i < n; i++) assert_int_equal(data[i], 0xA0u + i);
    /* exactly n bytes taken, all but the last ACKed, then a STOP */
    assert_int_equal(tg.n_read, n);
    assert_int_equal(model.acks, n - 1u);
    assert_int_equal(model.naks, 1);
    assert_int_equal(model.stops, 1);
    assert_int_equal(model.cr1 & I2C_CR1_POS, 0);
}

static void test_reads_of_every_length_nack_the_last_byte(void **state)
{
    (void)state;
    /* the reference manual's three cases: 1, 2 (POS), 3 and more (BTF) */
    const uint16_t lengths[] = {1, 2, 3, 4, 5, 9, 17};
    for (size_t i = 0; i < sizeof lengths / sizeof lengths[0]; i++) check_read(lengths[i]);
}

static void test_reads_survive_a_stretching_target(void **state)
{
    (void)state;
    model.stretch_ticks = 7;
    uint8_t data[9];
    assert_int_equal(transfer(true, data, sizeof data, 5000), BRG_I2C_DONE);
    assert_int_equal(tg.n_read, 9);
    assert_int_equal(model.naks, 1);
}

static void test_address_nak_ends_with_a_stop(void **state)
{
    (void)state;
    tg.refuse_address = true;
    uint8_t data[2] = {0x15, 0x20};
    assert_int_equal(transfer(false, data, 2, 1000), BRG_I2C_NAK_ADDRESS);
    assert_int_equal(tg.n_written, 0);
    assert_int_equal(model.stops, 1);
    assert_int_equal(model.sr1 & I2C_SR1_AF, 0); /* cleared */
}

static void test_data_nak_is_reported(void **state)
{
    (void)state;
    model.nak_data_at = 2;
    uint8_t data[4] = {0xE6, 1, 2, 3};
    assert_int_equal(transfer(false, data, 4, 1000), BRG_I2C_NAK_DATA);
    assert_int_equal(model.stops, 1);
}

static void test_lost_arbitration_is_a_bus_error(void **state)
{
    (void)state;
    model.lose_arbitration = true;
    uint8_t data[1] = {0};
    assert_int_equal(transfer(true, data, 1, 1000), BRG_I2C_BUS_ERROR);
}

static void test_a_busy_bus_never_starts_and_abort_resets(void **state)
{
    (void)state;
    model.stuck_clocks = UINT32_MAX;
    peripheral_reset();
    uint8_t data[1] = {0};
    assert_int_equal(transfer(true, data, 1, 5000), BRG_I2C_BUSY); /* waits, never hangs */
    assert_int_equal(model.starts, 0);
    const unsigned resets = model.swrsts;
    i2c1_master.abort(NULL);
    assert_int_equal(model.swrsts, resets + 1u);
    assert_int_equal(i2c1_master.poll(NULL), BRG_I2C_BUSY); /* idle: nothing under way */
}

static void test_recovery_on_gpio_clears_a_stuck_sda(void **state)
{
    (void)state;
    model.stuck_clocks = 6;
    peripheral_reset();
    const struct brg_recovery r = brg_i2c_recover(&i2c1_master.pins);
    assert_int_equal(r.clocks, 6);
    assert_true(r.released);
    assert_int_equal((model.moder >> 12) & 0xFu, 0xAu); /* back to I2C1 */
    assert_int_equal(model.sr2 & I2C_SR2_BUSY, 0);      /* and the BUSY flag reset */
    uint8_t data[1];
    assert_int_equal(transfer(true, data, 1, 1000), BRG_I2C_DONE);
}

static void test_dead_registers_never_hang(void **state)
{
    (void)state;
    model.dead = true; /* QEMU: I2C not modelled, reads 0 */
    uint8_t data[3] = {0x15, 0x22, 0};
    assert_int_equal(transfer(false, data, 2, 10000), BRG_I2C_BUSY);
    i2c1_master.abort(NULL);
    const struct brg_recovery r = brg_i2c_recover(&i2c1_master.pins); /* SDA reads low */
    assert_int_equal(r.clocks, BRG_RECOVERY_CLOCKS);
    assert_false(r.released);
}

/* ------------------------------------------- the bridge over the STM32 driver */
static int bridge_setup(void **state)
{
    (void)state;
    rig_reset(100);
    model_reset(&rig.dlpc.target);
    i2c1_init();
    rig.tick = model_tick;
    rig_use_master(&i2c1_master);
    return 0;
}

static void test_bridge_commands_over_the_stm32_driver(void **state)
{
    (void)state;
    const uint8_t mode = 1;
    struct answer a = rig_command(0x1A1B, &mode, 1, false);
    rig_assert_ack(&a);
    assert_int_equal(rig.dlpc.display_mode, 1);
    assert_int_equal(rig_read_byte(0x1A1B), 1);
    a = rig_command(0x0205, NULL, 0, true); /* a 17-byte read: status + 16 */
    rig_assert_ack(&a);
    assert_int_equal(a.len, DLPC350_REPLY_HEADER + 16u);
    assert_int_equal(a.payload[7], 3);
    const uint8_t bad = 9;
    a = rig_command(0x1A1B, &bad, 1, false);
    assert_int_equal(a.payload[0] & DLPC350_FLAG_NACK, DLPC350_FLAG_NACK);
}

static void test_bridge_over_the_driver_recovers_a_stuck_bus(void **state)
{
    (void)state;
    model.stuck_clocks = 4;
    peripheral_reset();
    struct answer a = rig_command(0x1A0C, NULL, 0, true);
    assert_int_equal(a.type, BRG_TYPE_ERROR);
    assert_int_equal(a.payload[0], BRG_ERR_BUS);
    assert_int_equal(rig.bridge.last_recovery.clocks, 4);
    assert_true(rig.bridge.last_recovery.released);
    assert_int_equal(rig_read_byte(0x1A0C), 0);
}

static void test_bridge_over_dead_registers_answers_a_bus_error(void **state)
{
    (void)state;
    model.dead = true;
    const struct answer a = rig_command(0x1A0C, NULL, 0, true);
    assert_int_equal(a.type, BRG_TYPE_ERROR);
    assert_int_equal(a.payload[0], BRG_ERR_BUS);
    assert_true(a.took_us < 100000u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_init_programs_the_bus_speed_and_pins, driver_setup),
        cmocka_unit_test_setup(test_write_sends_every_byte_then_stops, driver_setup),
        cmocka_unit_test_setup(test_reads_of_every_length_nack_the_last_byte, driver_setup),
        cmocka_unit_test_setup(test_reads_survive_a_stretching_target, driver_setup),
        cmocka_unit_test_setup(test_address_nak_ends_with_a_stop, driver_setup),
        cmocka_unit_test_setup(test_data_nak_is_reported, driver_setup),
        cmocka_unit_test_setup(test_lost_arbitration_is_a_bus_error, driver_setup),
        cmocka_unit_test_setup(test_a_busy_bus_never_starts_and_abort_resets, driver_setup),
        cmocka_unit_test_setup(test_recovery_on_gpio_clears_a_stuck_sda, driver_setup),
        cmocka_unit_test_setup(test_dead_registers_never_hang, driver_setup),
        cmocka_unit_test_setup(test_bridge_commands_over_the_stm32_driver, bridge_setup),
        cmocka_unit_test_setup(test_bridge_over_the_driver_recovers_a_stuck_bus, bridge_setup),
        cmocka_unit_test_setup(test_bridge_over_dead_registers_answers_a_bus_error, bridge_setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
