/* The STM32 I2C1 driver (firmware/board/stm32f4/i2c1.c) on the host, against
 * a model of the STM32F4 I2C peripheral (RM0090 section 27: SB/ADDR/TXE/BTF/
 * RXNE and their clearing sequences, ACK and POS, START/STOP, AF/ARLO, SWRST)
 * and of GPIOB for the bus recovery, with a target behind it that can NAK,
 * stretch the clock, hold SDA low or lose arbitration.  Then the bridge core on
 * top of the driver, with the simulated DLPC350 as the target: the whole STM32
 * path of a command.  And the QEMU case: every register reads 0. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "board_stm32f4.h"
#include "bridge_rig.h"
#include "regs.h"

/* ------------------------------------------------------------------ model */
#define GPIO_MODER_OFF 0x00u
#define GPIO_IDR_OFF 0x10u
#define GPIO_BSRR_OFF 0x18u
#define SCL_PIN 6u
#define SDA_PIN 7u

enum phase { P_IDLE, P_ADDRESS, P_ADDRESSED, P_TX, P_RX, P_NAKED };

static struct {
    bool dead; /* QEMU: the peripheral is not modelled, every read is 0 */
    uint32_t cr1, cr2, ccr, trise, sr1, sr2;
    bool sr1_read;
    enum phase phase;
    bool reading;
    /* transmit */
    bool dr_full, shift_busy;
    uint8_t dr, shift;
    /* receive */
    bool rx_dr_full, rx_shift_full, rx_done, ack_next;
    uint8_t rx_dr, rx_shift;
    /* the wire and the target */
    const struct sim_i2c_target *target;
    bool nak_address, lose_arbitration;
    unsigned nak_data_at, data_bytes, stretch_ticks, stretch_left;
    uint32_t stuck_clocks; /* SDA held low for this many SCL pulses (UINT32_MAX: for ever) */
    uint32_t moder, odr, other_gpio[8];
    /* what happened */
    unsigned starts, stops, scl_pulses, reads, acks, naks, swrsts, target_calls_after_nack;
} m;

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

static bool sda_stuck(void) { return m.stuck_clocks != 0u; }

static void peripheral_reset(void)
{
    m.cr1 = m.cr2 = m.ccr = m.trise = m.sr1 = 0;
    m.sr2 = sda_stuck() ? I2C_SR2_BUSY : 0u; /* a held SDA looks like a busy bus */
    m.phase = P_IDLE;
    m.dr_full = m.shift_busy = m.rx_dr_full = m.rx_shift_full = m.rx_done = false;
}

static void model_reset(const struct sim_i2c_target *target)
{
    memset(&m, 0, sizeof m);
    m.target = target;
    m.odr = (1u << SCL_PIN) | (1u << SDA_PIN);
    peripheral_reset();
}

static void generate_stop(void)
{
    if (m.phase != P_IDLE) m.target->stop(m.target->ctx);
    m.stops++;
    m.cr1 &= ~(I2C_CR1_STOP | I2C_CR1_START);
    m.sr1 = 0;
    m.sr2 = sda_stuck() ? I2C_SR2_BUSY : 0u;
    m.phase = P_IDLE;
    m.dr_full = m.shift_busy = m.rx_dr_full = m.rx_shift_full = m.rx_done = false;
}

static uint32_t sr1_now(void)
{
    uint32_t sr1 = m.sr1 & ~(I2C_SR1_TXE | I2C_SR1_BTF | I2C_SR1_RXNE);
    if (m.phase == P_TX) {
        if (!m.dr_full) sr1 |= I2C_SR1_TXE;
        if (!m.dr_full && !m.shift_busy && m.data_bytes) sr1 |= I2C_SR1_BTF;
    }
    if (m.phase == P_RX) {
        if (m.rx_dr_full) sr1 |= I2C_SR1_RXNE;
        if (m.rx_dr_full && m.rx_shift_full) sr1 |= I2C_SR1_BTF;
    }
    return sr1;
}

/* One byte time on the bus. */
static void model_tick(void)
{
    if (m.dead) return;
    if (m.stretch_left) { /* the target holds SCL low */
        m.stretch_left--;
        return;
    }
    if ((m.cr1 & I2C_CR1_START) && !(m.sr2 & I2C_SR2_BUSY) && m.phase == P_IDLE) {
        m.cr1 &= ~I2C_CR1_START;
        m.sr1 |= I2C_SR1_SB;
        m.sr2 |= I2C_SR2_BUSY | 1u; /* MSL */
        m.starts++;
        return;
    }
    switch (m.phase) {
    case P_ADDRESS:
        if (m.lose_arbitration) {
            m.lose_arbitration = false;
            m.sr1 |= I2C_SR1_ARLO;
            m.sr2 = 0;
            m.phase = P_IDLE;
            return;
        }
        if (m.nak_address || !m.target->address(m.target->ctx, m.reading)) {
            m.sr1 |= I2C_SR1_AF;
            m.phase = P_NAKED;
        } else {
            m.sr1 |= I2C_SR1_ADDR;
            m.phase = P_ADDRESSED;
        }
        return;
    case P_TX:
        if (m.shift_busy) { /* the byte in the shift register reaches the target */
            m.shift_busy = false;
            m.data_bytes++;
            const bool refused = m.nak_data_at == m.data_bytes;
            if (!m.target->write(m.target->ctx, m.shift) || refused) {
                m.sr1 |= I2C_SR1_AF;
                m.phase = P_NAKED;
                return;
            }
            m.stretch_left = m.stretch_ticks;
        }
        if (m.dr_full) {
            m.shift = m.dr;
            m.dr_full = false;
            m.shift_busy = true;
        } else if (m.cr1 & I2C_CR1_STOP) {
            generate_stop();
        }
        return;
    case P_RX:
        if (m.rx_done) {
            if (m.cr1 & I2C_CR1_STOP) generate_stop();
            return;
        }
        if (m.rx_shift_full) return; /* BTF: SCL stretched until DR is read */
        {
            const uint8_t b = m.target->read(m.target->ctx);
            m.reads++;
            bool ack;
            if (m.cr1 & I2C_CR1_POS) {
                ack = m.ack_next;
                m.ack_next = (m.cr1 & I2C_CR1_ACK) != 0u;
            } else {
                ack = (m.cr1 & I2C_CR1_ACK) != 0u;
            }
            if (ack) m.acks++;
            else m.naks++, m.rx_done = true;
            if (!m.rx_dr_full) m.rx_dr = b, m.rx_dr_full = true;
            else m.rx_shift = b, m.rx_shift_full = true;
            m.stretch_left = m.stretch_ticks;
        }
        return;
    case P_NAKED:
        if (m.cr1 & I2C_CR1_STOP) generate_stop();
        return;
    default:
        if (m.cr1 & I2C_CR1_STOP) generate_stop();
        return;
    }
}

static uint32_t gpio_idr(void)
{
    uint32_t idr = m.odr & ((1u << SCL_PIN) | (1u << SDA_PIN));
    if (sda_stuck()) idr &= ~(1u << SDA_PIN);
    return idr;
}

uint32_t i2c_model_read(uintptr_t addr);
uint32_t i2c_model_read(uintptr_t addr)
{
    if (m.dead) return 0;
    switch (addr) {
    case I2C1_BASE + I2C_CR1: return m.cr1;
    case I2C1_BASE + I2C_CR2: return m.cr2;
    case I2C1_BASE + I2C_SR1: m.sr1_read = true; return sr1_now();
    case I2C1_BASE + I2C_SR2:
        if ((m.sr1 & I2C_SR1_ADDR) && m.sr1_read) { /* SR1 then SR2: ADDR cleared */
            m.sr1 &= ~I2C_SR1_ADDR;
            m.phase = m.reading ? P_RX : P_TX;
            m.ack_next = (m.cr1 & I2C_CR1_ACK) != 0u;
            m.data_bytes = 0;
        }
        m.sr1_read = false;
        return m.sr2;
    case I2C1_BASE + I2C_DR: {
        const uint8_t v = m.rx_dr;
        if (m.rx_dr_full) {
            m.rx_dr_full = false;
            if (m.rx_shift_full) m.rx_dr = m.rx_shift, m.rx_dr_full = true, m.rx_shift_full = false;
        }
        return v;
    }
    case GPIOB_BASE + GPIO_MODER_OFF: return m.moder;
    case GPIOB_BASE + GPIO_IDR_OFF: return gpio_idr();
    default: return m.other_gpio[(addr >> 2) & 7u];
    }
}

static void gpio_bsrr(uint32_t v)
{
    const bool gpio = ((m.moder >> (2u * SCL_PIN)) & 3u) == 1u;
    const uint32_t before = m.odr;
    m.odr = (m.odr | (v & 0xFFFFu)) & ~(v >> 16);
    if (gpio && !(before & (1u << SCL_PIN)) && (m.odr & (1u << SCL_PIN))) {
        m.scl_pulses++;
        if (m.stuck_clocks && m.stuck_clocks != UINT32_MAX) m.stuck_clocks--;
    }
}

void i2c_model_write(uintptr_t addr, uint32_t value);
void i2c_model_write(uintptr_t addr, uint32_t value)
{
    if (m.dead) return;
    switch (addr) {
    case I2C1_BASE + I2C_CR1:
        if (value & I2C_CR1_SWRST) {
            m.swrsts++;
            peripheral_reset();
            m.cr1 = value;
            return;
        }
        m.cr1 = value;
        return;
    case I2C1_BASE + I2C_CR2: m.cr2 = value; return;
    case I2C1_BASE + I2C_CCR: m.ccr = value; return;
    case I2C1_BASE + I2C_TRISE: m.trise = value; return;
    case I2C1_BASE + I2C_SR1: /* rc_w0 error flags */
        m.sr1 &= value | ~(I2C_SR1_AF | I2C_SR1_BERR | I2C_SR1_ARLO | I2C_SR1_OVR);
        return;
    case I2C1_BASE + I2C_DR:
        if ((m.sr1 & I2C_SR1_SB) && m.sr1_read) { /* SR1 then DR: the address */
            m.sr1 &= ~I2C_SR1_SB;
            m.reading = value & 1u;
            m.phase = P_ADDRESS;
        } else if (m.phase == P_TX) {
            m.dr = (uint8_t)value;
            m.dr_full = true;
        }
        m.sr1_read = false;
        return;
    case GPIOB_BASE + GPIO_MODER_OFF: m.moder = value; return;
    case GPIOB_BASE + GPIO_BSRR_OFF: gpio_bsrr(value); return;
    default: m.other_gpio[(addr >> 2) & 7u] = value; return;
    }
}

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
    assert_int_equal(m.cr2, 42); /* APB1 MHz */
#if TRG_I2C_KHZ == 400u
    assert_int_equal(m.ccr, I2C_CCR_FS | 35u); /* fast mode: 42 MHz / (3 x 400 kHz) */
    assert_int_equal(m.trise, 13);             /* 300 ns rise time */
#else
    assert_int_equal(m.ccr, 210);  /* standard mode: 42 MHz / (2 x 100 kHz) */
    assert_int_equal(m.trise, 43); /* 1000 ns rise time */
#endif
    assert_int_equal(m.cr1 & I2C_CR1_PE, I2C_CR1_PE);
    assert_int_equal((m.moder >> 12) & 0xFu, 0xAu); /* PB6/PB7 alternate function */
}

static void test_write_sends_every_byte_then_stops(void **state)
{
    (void)state;
    uint8_t data[5] = {0xE9, 1, 2, 3, 4};
    assert_int_equal(transfer(false, data, sizeof data, 1000), BRG_I2C_DONE);
    assert_int_equal(tg.n_written, 5);
    assert_memory_equal(tg.written, data, 5);
    assert_int_equal(m.starts, 1);
    assert_int_equal(m.stops, 1);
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
    assert_int_equal(m.acks, n - 1u);
    assert_int_equal(m.naks, 1);
    assert_int_equal(m.stops, 1);
    assert_int_equal(m.cr1 & I2C_CR1_POS, 0);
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
    m.stretch_ticks = 7;
    uint8_t data[9];
    assert_int_equal(transfer(true, data, sizeof data, 5000), BRG_I2C_DONE);
    assert_int_equal(tg.n_read, 9);
    assert_int_equal(m.naks, 1);
}

static void test_address_nak_ends_with_a_stop(void **state)
{
    (void)state;
    tg.refuse_address = true;
    uint8_t data[2] = {0x15, 0x20};
    assert_int_equal(transfer(false, data, 2, 1000), BRG_I2C_NAK_ADDRESS);
    assert_int_equal(tg.n_written, 0);
    assert_int_equal(m.stops, 1);
    assert_int_equal(m.sr1 & I2C_SR1_AF, 0); /* cleared */
}

static void test_data_nak_is_reported(void **state)
{
    (void)state;
    m.nak_data_at = 2;
    uint8_t data[4] = {0xE6, 1, 2, 3};
    assert_int_equal(transfer(false, data, 4, 1000), BRG_I2C_NAK_DATA);
    assert_int_equal(m.stops, 1);
}

static void test_lost_arbitration_is_a_bus_error(void **state)
{
    (void)state;
    m.lose_arbitration = true;
    uint8_t data[1] = {0};
    assert_int_equal(transfer(true, data, 1, 1000), BRG_I2C_BUS_ERROR);
}

static void test_a_busy_bus_never_starts_and_abort_resets(void **state)
{
    (void)state;
    m.stuck_clocks = UINT32_MAX;
    peripheral_reset();
    uint8_t data[1] = {0};
    assert_int_equal(transfer(true, data, 1, 5000), BRG_I2C_BUSY); /* waits, never hangs */
    assert_int_equal(m.starts, 0);
    const unsigned resets = m.swrsts;
    i2c1_master.abort(NULL);
    assert_int_equal(m.swrsts, resets + 1u);
    assert_int_equal(i2c1_master.poll(NULL), BRG_I2C_BUSY); /* idle: nothing under way */
}

static void test_recovery_on_gpio_clears_a_stuck_sda(void **state)
{
    (void)state;
    m.stuck_clocks = 6;
    peripheral_reset();
    const struct brg_recovery r = brg_i2c_recover(&i2c1_master.pins);
    assert_int_equal(r.clocks, 6);
    assert_true(r.released);
    assert_int_equal((m.moder >> 12) & 0xFu, 0xAu); /* back to I2C1 */
    assert_int_equal(m.sr2 & I2C_SR2_BUSY, 0);      /* and the BUSY flag reset */
    uint8_t data[1];
    assert_int_equal(transfer(true, data, 1, 1000), BRG_I2C_DONE);
}

static void test_dead_registers_never_hang(void **state)
{
    (void)state;
    m.dead = true; /* QEMU: I2C not modelled, reads 0 */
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
    m.stuck_clocks = 4;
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
    m.dead = true;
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
