/* The projector bridge end to end on the host, under ASan/UBSan: frames in,
 * the forwarding state machine, the I2C layer over the posix board's simulated
 * bus with a fault-injecting target (the simulated DLPC350), answers out.
 * Faults: address NAK (controller absent), "not ready" status, data NAK, clock
 * stretching within and beyond the deadline, SDA stuck for a few clocks and for
 * ever, a bus error; plus the portable recovery against a pin-level model. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "bridge_rig.h"

enum {
    CMD_VERSION = 0x0205, CMD_HW_STATUS = 0x1A0A, CMD_MAIN_STATUS = 0x1A0C,
    CMD_VALIDATE = 0x1A1A, CMD_DISPLAY_MODE = 0x1A1B, CMD_PATTERN_SOURCE = 0x1A22,
    CMD_TRIGGER_MODE = 0x1A23, CMD_START_STOP = 0x1A24, CMD_EXPOSURE_PERIOD = 0x1A29,
    CMD_LUT_CONFIG = 0x1A31, CMD_MAILBOX_ADDRESS = 0x1A32, CMD_MAILBOX_CONTROL = 0x1A33,
    CMD_MAILBOX_DATA = 0x1A34,
};

static int setup(void **state)
{
    (void)state;
    rig_reset(100);
    return 0;
}

static void write1(uint16_t cmd, uint8_t value)
{
    const struct answer a = rig_command(cmd, &value, 1, false);
    rig_assert_ack(&a);
    assert_int_equal(a.len, DLPC350_REPLY_HEADER); /* a write's reply has no data */
}

static uint8_t bridge_error(const struct answer *a)
{
    assert_int_equal(a->type, BRG_TYPE_ERROR);
    assert_int_equal(a->len, 1);
    return a->payload[0];
}

/* ------------------------------------------------------------- the protocol */
static void test_hello_answers_info(void **state)
{
    (void)state;
    rig_send_frame(BRG_TYPE_HELLO, NULL, 0);
    const struct answer a = rig_answer(1000);
    assert_int_equal(a.type, BRG_TYPE_INFO);
    assert_int_equal(a.len, BRG_INFO_LEN);
    assert_int_equal(a.payload[0], BRG_LINK_VERSION);
    assert_int_equal(a.payload[4], 2);                   /* board */
    assert_int_equal(a.payload[5], DLPC350_I2C_ADDRESS);
    assert_int_equal(a.payload[6] | a.payload[7] << 8, 100);
    assert_int_equal(rig.bus.transfers, 0); /* answered by the bridge alone */
}

static void test_write_and_read_back_over_i2c(void **state)
{
    (void)state;
    write1(CMD_DISPLAY_MODE, 1);
    assert_int_equal(rig.dlpc.display_mode, 1);
    assert_int_equal(rig_read_byte(CMD_DISPLAY_MODE), 1);
    const struct answer v = rig_command(CMD_VERSION, NULL, 0, true);
    rig_assert_ack(&v);
    assert_int_equal(v.len, DLPC350_REPLY_HEADER + 16u);
    assert_int_equal(v.payload[0], DLPC350_FLAG_READ | DLPC350_FLAG_REPLY);
    assert_int_equal(v.payload[7], 3); /* application 3.0.0, little-endian */
    /* write: 1 transfer + status read; read: request + answer */
    assert_int_equal(rig.bus.transfers, 6);
}

static void test_refused_write_is_a_nack_reply(void **state)
{
    (void)state;
    const uint8_t value = 7;
    const struct answer a = rig_command(CMD_DISPLAY_MODE, &value, 1, false);
    assert_int_equal(a.type, BRG_TYPE_REPLY);
    assert_int_equal(a.payload[0], DLPC350_FLAG_REPLY | DLPC350_FLAG_NACK);
    assert_int_equal(a.len, DLPC350_REPLY_HEADER);
    assert_string_equal(sim_dlpc350_refusal(&rig.dlpc, 0),
                        "0x1A1B (display mode): display mode 7 not 0 or 1");
    const struct answer w = rig_command(CMD_EXPOSURE_PERIOD, (const uint8_t *)"\x01\x02", 2, false);
    assert_int_equal(w.payload[0] & DLPC350_FLAG_NACK, DLPC350_FLAG_NACK);
    assert_string_equal(sim_dlpc350_refusal(&rig.dlpc, 0),
                        "0x1A29 (exposure/period): needs 8 data bytes, got 2");
}

static void test_write_without_reply_is_forwarded(void **state)
{
    (void)state;
    const uint8_t packet[] = {0x00, 9, 3, 0, 0x1B, 0x1A, 1}; /* no reply bit */
    rig_send_frame(BRG_TYPE_COMMAND, packet, sizeof packet);
    const struct answer a = rig_answer(100000);
    assert_int_equal(a.type, BRG_TYPE_FORWARDED);
    assert_int_equal(a.len, 0);
    assert_int_equal(rig.dlpc.display_mode, 1);
    assert_int_equal(rig.bus.transfers, 1); /* no status read */
}

static void test_bad_packets_never_reach_the_bus(void **state)
{
    (void)state;
    const uint8_t short_packet[] = {0x40, 1, 1, 0, 0x1B};
    const uint8_t wrong_length[] = {0x40, 1, 9, 0, 0x1B, 0x1A, 1};
    const uint8_t unknown[] = {0x40, 1, 2, 0, 0x99, 0x1A};
    const uint8_t read_mailbox[] = {0xC0, 1, 2, 0, 0x34, 0x1A};
    const uint8_t write_status[] = {0x40, 1, 3, 0, 0x0A, 0x1A, 0};
    const struct { const uint8_t *p; size_t n; uint8_t code; } cases[] = {
        {short_packet, sizeof short_packet, BRG_ERR_PACKET},
        {wrong_length, sizeof wrong_length, BRG_ERR_PACKET},
        {unknown, sizeof unknown, BRG_ERR_UNSUPPORTED},
        {read_mailbox, sizeof read_mailbox, BRG_ERR_UNSUPPORTED},
        {write_status, sizeof write_status, BRG_ERR_UNSUPPORTED},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        rig_send_frame(BRG_TYPE_COMMAND, cases[i].p, cases[i].n);
        const struct answer a = rig_answer(1000);
        assert_int_equal(bridge_error(&a), cases[i].code);
    }
    assert_int_equal(rig.bus.transfers, 0);
}

static void test_frame_faults_are_answered_and_the_next_frame_served(void **state)
{
    (void)state;
    uint8_t wire[32];
    const uint8_t packet[] = {0xC0, 1, 2, 0, 0x0C, 0x1A};
    size_t n = brg_frame_encode(wire, sizeof wire, BRG_TYPE_COMMAND, packet, sizeof packet);
    wire[n - 2u] ^= 0x01u;
    rig_send_bytes(wire, n);
    const uint8_t long_frame[] = {0xA5, 0x5A, 0x01, 0x01, 0x02};
    rig_send_bytes(long_frame, sizeof long_frame);
    const uint8_t odd_type[] = {0xA5, 0x5A, 0x42, 0x00, 0x00, 0x00, 0x00};
    rig_send_bytes(odd_type, sizeof odd_type);
    rig.seq = 0;
    struct answer a = rig_answer(1000);
    assert_int_equal(bridge_error(&a), BRG_ERR_CRC);
    a = rig_answer(1000);
    assert_int_equal(bridge_error(&a), BRG_ERR_LENGTH);
    a = rig_answer(1000);
    assert_int_equal(bridge_error(&a), BRG_ERR_TYPE);
    assert_int_equal(rig_read_byte(CMD_MAIN_STATUS), 0);
}

static void test_a_frame_the_host_abandoned_is_dropped(void **state)
{
    (void)state;
    uint8_t wire[32];
    const uint8_t packet[] = {0xC0, 1, 2, 0, 0x0C, 0x1A};
    const size_t n = brg_frame_encode(wire, sizeof wire, BRG_TYPE_COMMAND, packet, sizeof packet);
    rig_send_bytes(wire, n / 2u); /* the host died mid-frame */
    for (unsigned i = 0; i < 20000u; i++) {
        brg_bridge_poll(&rig.bridge, rig.now_us);
        rig.now_us += 10u;
    }
    assert_int_equal(rig.out_len, 0);
    assert_int_equal(rig.bridge.count.partial_frames_dropped, 1);
    assert_int_equal(rig_read_byte(CMD_MAIN_STATUS), 0); /* no CRC error first */
}

static void test_answer_waits_for_room_on_the_serial_port(void **state)
{
    (void)state;
    rig.tx_room = 0;
    rig_send_frame(BRG_TYPE_HELLO, NULL, 0);
    for (unsigned i = 0; i < 100u; i++) brg_bridge_poll(&rig.bridge, rig.now_us += 10u);
    assert_int_equal(rig.out_len, 0);
    assert_true(brg_bridge_busy(&rig.bridge));
    rig.tx_room = 3; /* a few bytes at a time */
    const struct answer a = rig_answer(10000);
    assert_int_equal(a.type, BRG_TYPE_INFO);
}

/* ------------------------------------------------------------- the I2C side */
static void test_absent_controller_is_error_4_after_the_answer_wait(void **state)
{
    (void)state;
    rig.bus.fault.absent = true;
    const struct answer a = rig_command(CMD_HW_STATUS, NULL, 0, true);
    assert_int_equal(bridge_error(&a), BRG_ERR_NO_ANSWER);
    assert_true(a.took_us >= BRG_ANSWER_WAIT_US - BRG_RETRY_US);
    assert_true(a.took_us < BRG_ANSWER_WAIT_US + 5000u);
    assert_true(rig.bridge.count.address_retries >= 50u);
    rig.bus.fault.absent = false; /* plugged back in */
    assert_int_equal(rig_read_byte(CMD_HW_STATUS), 0x01);
}

static void test_not_ready_status_is_read_again(void **state)
{
    (void)state;
    rig.dlpc.busy_reads = 5;
    write1(CMD_DISPLAY_MODE, 1);
    assert_int_equal(rig.bridge.count.status_retries, 5);
    rig.dlpc.busy_reads = 1000000; /* never ready */
    const uint8_t value = 0;
    const struct answer a = rig_command(CMD_DISPLAY_MODE, &value, 1, false);
    assert_int_equal(bridge_error(&a), BRG_ERR_NO_ANSWER);
}

static void test_data_nak_is_a_bus_error(void **state)
{
    (void)state;
    rig.bus.fault.nak_data_at = 3;
    const uint8_t ep[8] = {0x8D, 0x20, 0, 0, 0x10, 0x27, 0, 0};
    const struct answer a = rig_command(CMD_EXPOSURE_PERIOD, ep, sizeof ep, false);
    assert_int_equal(bridge_error(&a), BRG_ERR_BUS);
    const struct answer b = rig_command(CMD_EXPOSURE_PERIOD, ep, sizeof ep, false);
    rig_assert_ack(&b);
    assert_int_equal(rig.dlpc.exposure_us, 8333);
}

static void test_clock_stretching_within_the_deadline_is_waited_for(void **state)
{
    (void)state;
    rig.bus.fault.stretch_us = 800; /* per byte: 8 ms for a 10-byte transfer */
    const uint8_t ep[8] = {0x8D, 0x20, 0, 0, 0x10, 0x27, 0, 0};
    const struct answer a = rig_command(CMD_EXPOSURE_PERIOD, ep, sizeof ep, false);
    rig_assert_ack(&a);
    assert_true(a.took_us > 8000u);
    assert_int_equal(rig.bridge.count.timeouts, 0);
}

static void test_clock_stretched_past_the_deadline_times_out_and_recovers(void **state)
{
    (void)state;
    rig.bus.fault.stretch_us = 20000;
    const struct answer a = rig_command(CMD_HW_STATUS, NULL, 0, true);
    assert_int_equal(bridge_error(&a), BRG_ERR_BUS);
    assert_int_equal(rig.bridge.count.timeouts, 1);
    assert_int_equal(rig.bus.aborts, 1);
    assert_int_equal(rig.bridge.count.recoveries, 1);
    assert_true(rig.bridge.last_recovery.released);
    assert_true(a.took_us <= brg_i2c_transfer_timeout_us(2, 100) + 100u);
    rig.bus.fault.stretch_us = 0;
    assert_int_equal(rig_read_byte(CMD_HW_STATUS), 0x01);
}

static void test_stuck_sda_is_cleared_by_nine_clocks_at_most(void **state)
{
    (void)state;
    sim_i2c_stick_sda(&rig.bus, 5);
    const struct answer a = rig_command(CMD_MAIN_STATUS, NULL, 0, true);
    assert_int_equal(bridge_error(&a), BRG_ERR_BUS); /* this command is lost ... */
    assert_int_equal(rig.bridge.last_recovery.clocks, 5);
    assert_true(rig.bridge.last_recovery.released);
    assert_int_equal(rig_read_byte(CMD_MAIN_STATUS), 0); /* ... the next one works */
    assert_int_equal(rig.bridge.count.recoveries_failed, 0);
}

static void test_sda_stuck_for_ever_fails_every_command_and_says_so(void **state)
{
    (void)state;
    sim_i2c_stick_sda(&rig.bus, SIM_I2C_STUCK_FOREVER);
    for (int i = 0; i < 3; i++) {
        const struct answer a = rig_command(CMD_MAIN_STATUS, NULL, 0, true);
        assert_int_equal(bridge_error(&a), BRG_ERR_BUS);
        assert_int_equal(rig.bridge.last_recovery.clocks, BRG_RECOVERY_CLOCKS);
        assert_false(rig.bridge.last_recovery.released);
    }
    assert_int_equal(rig.bridge.count.recoveries_failed, 3);
}

static void test_bus_error_recovers_the_bus(void **state)
{
    (void)state;
    rig.bus.fault.bus_error = true;
    const struct answer a = rig_command(CMD_MAIN_STATUS, NULL, 0, true);
    assert_int_equal(bridge_error(&a), BRG_ERR_BUS);
    assert_int_equal(rig.bridge.count.recoveries, 1);
    assert_int_equal(rig_read_byte(CMD_MAIN_STATUS), 0);
}

static void test_a_bus_stuck_at_boot_is_recovered_at_init(void **state)
{
    (void)state;
    sim_i2c_stick_sda(&rig.bus, 3);
    brg_bridge_init(&rig.bridge, &rig.serial, &rig.i2c,
                    &(struct brg_info){2, DLPC350_I2C_ADDRESS, 0});
    assert_int_equal(rig.bridge.count.recoveries, 1);
    assert_int_equal(rig.bridge.last_recovery.clocks, 3);
    assert_int_equal(rig_read_byte(CMD_HW_STATUS), 0x01);
}

/* ------------------------------------------- a whole programming run over I2C */
static uint32_t lut_word(unsigned number, bool swap)
{
    /* external positive trigger, 8-bit, white, insert black */
    return 1u | number << 2 | 8u << 8 | 7u << 12 | 1u << 17 | (swap ? 1u : 0u) << 18;
}

static void program(uint32_t exposure_us, uint32_t period_us)
{
    write1(CMD_START_STOP, 0);
    write1(CMD_DISPLAY_MODE, 1);
    write1(CMD_PATTERN_SOURCE, 3);
    write1(CMD_TRIGGER_MODE, 1);
    const uint8_t ep[8] = {(uint8_t)exposure_us, (uint8_t)(exposure_us >> 8), 0, 0,
                           (uint8_t)period_us, (uint8_t)(period_us >> 8), 0, 0};
    struct answer a = rig_command(CMD_EXPOSURE_PERIOD, ep, sizeof ep, false);
    rig_assert_ack(&a);
    write1(CMD_MAILBOX_CONTROL, 1);
    write1(CMD_MAILBOX_ADDRESS, 0);
    const uint8_t image = 0;
    a = rig_command(CMD_MAILBOX_DATA, &image, 1, false);
    rig_assert_ack(&a);
    write1(CMD_MAILBOX_CONTROL, 2);
    write1(CMD_MAILBOX_ADDRESS, 0);
    uint8_t words[9];
    for (unsigned i = 0; i < 3u; i++) {
        const uint32_t w = lut_word(i, i == 0u);
        words[3u * i] = (uint8_t)w;
        words[3u * i + 1u] = (uint8_t)(w >> 8);
        words[3u * i + 2u] = (uint8_t)(w >> 16);
    }
    a = rig_command(CMD_MAILBOX_DATA, words, sizeof words, false);
    rig_assert_ack(&a);
    write1(CMD_MAILBOX_CONTROL, 0);
    const uint8_t config[4] = {2, 1, 2, 0};
    a = rig_command(CMD_LUT_CONFIG, config, sizeof config, false);
    rig_assert_ack(&a);
}

static uint8_t validate(void)
{
    write1(CMD_VALIDATE, 0);
    assert_true(rig_read_byte(CMD_VALIDATE) & 0x80u); /* busy on the first poll */
    return rig_read_byte(CMD_VALIDATE);
}

static void test_programming_run_validates_starts_and_plays(void **state)
{
    (void)state;
    program(8333, 10000);
    const uint8_t start = 2;
    struct answer a = rig_command(CMD_START_STOP, &start, 1, false);
    assert_int_equal(a.payload[0] & DLPC350_FLAG_NACK, DLPC350_FLAG_NACK); /* not validated */
    assert_true(rig_read_byte(CMD_HW_STATUS) & 0x80u);                     /* sequencer error */
    assert_int_equal(validate(), 0);
    write1(CMD_START_STOP, 2);
    assert_int_equal(rig_read_byte(CMD_MAIN_STATUS), 0x02);
    for (unsigned pulse = 0; pulse < 7u; pulse++) {
        struct sim_dlpc350_shown shown;
        assert_true(sim_dlpc350_trigger(&rig.dlpc, &shown));
        assert_int_equal(shown.lut_index, pulse % 3u);
        assert_int_equal(shown.number, pulse % 3u);
        assert_int_equal(shown.image, 0);
    }
    const uint8_t ep[8] = {0};
    a = rig_command(CMD_EXPOSURE_PERIOD, ep, sizeof ep, false); /* refused while running */
    assert_int_equal(a.payload[0] & DLPC350_FLAG_NACK, DLPC350_FLAG_NACK);
    assert_string_equal(sim_dlpc350_refusal(&rig.dlpc, 0),
                        "0x1A29 (exposure/period): stop the pattern sequence first");
}

static void test_validation_sets_the_documented_bits(void **state)
{
    (void)state;
    program(4000, 10000); /* below the 8-bit minimum exposure */
    assert_int_equal(validate() & 0x01u, 0x01u);
    program(8333, 8400); /* less than 230 µs of black fill */
    assert_int_equal(validate() & 0x10u, 0x10u);
    program(12000, 10000); /* exposure above the period */
    assert_int_equal(validate() & 0x01u, 0x01u);
}

static void test_power_cycle_forgets_everything_but_the_flash(void **state)
{
    (void)state;
    program(8333, 10000);
    assert_int_equal(validate(), 0);
    sim_dlpc350_power_cycle(&rig.dlpc);
    assert_int_equal(rig_read_byte(CMD_DISPLAY_MODE), 0);
    assert_int_equal(rig.dlpc.flash[1].slots, 24);
    const uint8_t start = 2;
    const struct answer a = rig_command(CMD_START_STOP, &start, 1, false);
    assert_int_equal(a.payload[0] & DLPC350_FLAG_NACK, DLPC350_FLAG_NACK);
}

/* ------------------------------------------ the recovery on a pin-level model */
static struct {
    bool gpio, scl, sda_master;
    unsigned stuck_clocks, rises, scl_low_for; /* half bits SCL stays low (stretching) */
    bool stop_seen, scl_stuck_low;
    unsigned half_bits;
} pins;

static bool model_sda(void) { return pins.sda_master && pins.stuck_clocks == 0u; }
static bool model_scl(void) { return pins.scl && pins.scl_low_for == 0u && !pins.scl_stuck_low; }
static void m_take(void *c, bool gpio) { (void)c; pins.gpio = gpio; }
static void m_scl(void *c, bool high)
{
    (void)c;
    assert_true(pins.gpio);
    if (high && !pins.scl) {
        pins.rises++;
        if (pins.stuck_clocks) pins.stuck_clocks--;
    }
    pins.scl = high;
}
static void m_sda(void *c, bool high)
{
    (void)c;
    assert_true(pins.gpio);
    if (high && !pins.sda_master && model_scl()) pins.stop_seen = true; /* SDA up, SCL high */
    pins.sda_master = high;
}
static bool m_scl_read(void *c) { (void)c; return model_scl(); }
static bool m_sda_read(void *c) { (void)c; return model_sda(); }
static void m_half_bit(void *c)
{
    (void)c;
    pins.half_bits++;
    if (pins.scl && pins.scl_low_for) pins.scl_low_for--;
}

static const struct brg_i2c_pins model_pins = {NULL, m_take, m_scl, m_sda, m_scl_read,
                                               m_sda_read, m_half_bit};

static void test_recovery_clocks_until_sda_rises_then_stops(void **state)
{
    (void)state;
    memset(&pins, 0, sizeof pins);
    pins.scl = pins.sda_master = true;
    pins.stuck_clocks = 4;
    const struct brg_recovery r = brg_i2c_recover(&model_pins);
    assert_int_equal(r.clocks, 4);
    assert_true(r.released);
    assert_true(pins.stop_seen);
    assert_false(pins.gpio); /* the pins are handed back to the peripheral */
}

static void test_recovery_waits_for_a_stretching_target(void **state)
{
    (void)state;
    memset(&pins, 0, sizeof pins);
    pins.scl = pins.sda_master = true;
    pins.stuck_clocks = 1;
    pins.scl_low_for = 50; /* the target holds SCL after the master lets go */
    const struct brg_recovery r = brg_i2c_recover(&model_pins);
    assert_true(r.released);
    assert_true(pins.half_bits >= 50u);
}

static void test_recovery_gives_up_on_a_bus_held_for_ever(void **state)
{
    (void)state;
    memset(&pins, 0, sizeof pins);
    pins.scl = pins.sda_master = true;
    pins.stuck_clocks = 1000;
    struct brg_recovery r = brg_i2c_recover(&model_pins);
    assert_int_equal(r.clocks, BRG_RECOVERY_CLOCKS);
    assert_false(r.released);
    memset(&pins, 0, sizeof pins);
    pins.scl = pins.sda_master = true;
    pins.scl_stuck_low = true; /* SCL shorted low: bounded waits, then failure */
    r = brg_i2c_recover(&model_pins);
    assert_false(r.released);
    assert_true(pins.half_bits <= (BRG_RECOVERY_CLOCKS + 1u) * (BRG_RECOVERY_STRETCH_HALF_BITS + 4u));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_hello_answers_info, setup),
        cmocka_unit_test_setup(test_write_and_read_back_over_i2c, setup),
        cmocka_unit_test_setup(test_refused_write_is_a_nack_reply, setup),
        cmocka_unit_test_setup(test_write_without_reply_is_forwarded, setup),
        cmocka_unit_test_setup(test_bad_packets_never_reach_the_bus, setup),
        cmocka_unit_test_setup(test_frame_faults_are_answered_and_the_next_frame_served, setup),
        cmocka_unit_test_setup(test_a_frame_the_host_abandoned_is_dropped, setup),
        cmocka_unit_test_setup(test_answer_waits_for_room_on_the_serial_port, setup),
        cmocka_unit_test_setup(test_absent_controller_is_error_4_after_the_answer_wait, setup),
        cmocka_unit_test_setup(test_not_ready_status_is_read_again, setup),
        cmocka_unit_test_setup(test_data_nak_is_a_bus_error, setup),
        cmocka_unit_test_setup(test_clock_stretching_within_the_deadline_is_waited_for, setup),
        cmocka_unit_test_setup(test_clock_stretched_past_the_deadline_times_out_and_recovers, setup),
        cmocka_unit_test_setup(test_stuck_sda_is_cleared_by_nine_clocks_at_most, setup),
        cmocka_unit_test_setup(test_sda_stuck_for_ever_fails_every_command_and_says_so, setup),
        cmocka_unit_test_setup(test_bus_error_recovers_the_bus, setup),
        cmocka_unit_test_setup(test_a_bus_stuck_at_boot_is_recovered_at_init, setup),
        cmocka_unit_test_setup(test_programming_run_validates_starts_and_plays, setup),
        cmocka_unit_test_setup(test_validation_sets_the_documented_bits, setup),
        cmocka_unit_test_setup(test_power_cycle_forgets_everything_but_the_flash, setup),
        cmocka_unit_test(test_recovery_clocks_until_sda_rises_then_stops),
        cmocka_unit_test(test_recovery_waits_for_a_stretching_target),
        cmocka_unit_test(test_recovery_gives_up_on_a_bus_held_for_ever),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
