/* I2C1 master for the projector bridge: PB6 SCL, PB7 SDA (AF4, open drain;
 * the bus needs its pull-ups, 4.7 kOhm at 100 kHz, 2.2 kOhm at 400 kHz).
 *
 * Register-level and polled (RM0090 section 27.3.3, master mode): each poll
 * looks at the status flags once and moves on if the next event has happened,
 * so nothing here waits on a ready bit; the bridge core bounds every transfer
 * with a deadline and calls abort(), which resets the peripheral.  The
 * peripheral stretches SCL itself while software is late (BTF, ADDR pending),
 * so a slow main loop only slows the bus.  Reception follows the reference
 * manual's three cases (1 byte, 2 bytes with POS, more than 2 with BTF) so the
 * last byte is NACKed and the STOP lands after it.
 *
 * Registers go through IO_RD/IO_WR: the host tests replace them with a model
 * of the peripheral and a fault-injecting target (tests/firmware/test_stm32_i2c.c). */
#include "board_stm32f4.h"
#include "regs.h"
#include "trg/board.h"

#ifndef TRG_I2C_KHZ
#define TRG_I2C_KHZ 100u
#endif
#if TRG_I2C_KHZ != 100u && TRG_I2C_KHZ != 400u
#error "TRG_I2C_KHZ must be 100 or 400"
#endif

#ifdef TRG_HOST_I2C_MODEL
uint32_t i2c_model_read(uintptr_t addr);
void i2c_model_write(uintptr_t addr, uint32_t value);
#define IO_RD(addr) i2c_model_read((uintptr_t)(addr))
#define IO_WR(addr, value) i2c_model_write((uintptr_t)(addr), (uint32_t)(value))
#else
#define IO_RD(addr) REG32(addr)
#define IO_WR(addr, value) (REG32(addr) = (uint32_t)(value))
#endif
#define I2C_RD(off) IO_RD(I2C1_BASE + (off))
#define I2C_WR(off, value) IO_WR(I2C1_BASE + (off), value)
#define I2C_SET(off, bits) I2C_WR(off, I2C_RD(off) | (bits))
#define I2C_CLEAR(off, bits) I2C_WR(off, I2C_RD(off) & ~(uint32_t)(bits))

#define APB1_MHZ (SYSCLK_HZ / 4u / 1000000u) /* 42 */
#define PIN_SCL 6u
#define PIN_SDA 7u

enum step {
    STEP_IDLE,
    STEP_BUS_FREE,  /* waiting for BUSY to clear, then START */
    STEP_START,     /* waiting for SB: send the address */
    STEP_ADDRESS,   /* waiting for ADDR (or AF: nobody there) */
    STEP_WRITE,     /* feeding DR on TXE */
    STEP_WRITE_END, /* last byte in flight: BTF, then STOP */
    STEP_READ,      /* more than 3 bytes left: take them on RXNE */
    STEP_READ_3,    /* 3 left: BTF, then NACK + STOP around bytes N-2, N-1 */
    STEP_READ_2,    /* 2-byte read: BTF, then STOP and both bytes */
    STEP_READ_LAST, /* the last byte (NACKed, STOP set): RXNE */
    STEP_DONE,
};

static struct {
    uint8_t step;
    uint8_t address;
    bool read;
    uint8_t *data;
    uint16_t len, pos;
    enum brg_i2c_result result;
} bus;

static void peripheral_setup(void)
{
    I2C_WR(I2C_CR1, I2C_CR1_SWRST); /* clears a BUSY flag a glitch left stuck */
    I2C_WR(I2C_CR1, 0);
    I2C_WR(I2C_CR2, APB1_MHZ);
#if TRG_I2C_KHZ == 400u
    I2C_WR(I2C_CCR, I2C_CCR_FS | (APB1_MHZ * 1000000u / (3u * 400000u))); /* Tlow = 2 Thigh */
    I2C_WR(I2C_TRISE, APB1_MHZ * 300u / 1000u + 1u);                     /* 300 ns */
#else
    I2C_WR(I2C_CCR, APB1_MHZ * 1000000u / (2u * 100000u));
    I2C_WR(I2C_TRISE, APB1_MHZ + 1u); /* 1000 ns */
#endif
    I2C_WR(I2C_CR1, I2C_CR1_PE);
}

/* PB6/PB7 mode: 2 = alternate function (I2C1), 1 = GPIO output (recovery). */
static void pins_mode(uint32_t mode)
{
    const uint32_t moder = IO_RD(GPIOB_BASE + 0x00u) & ~(0xFu << (2u * PIN_SCL));
    IO_WR(GPIOB_BASE + 0x00u, moder | (mode * 5u) << (2u * PIN_SCL));
}

void i2c1_init(void)
{
    IO_WR(RCC_BASE + 0x30u, IO_RD(RCC_BASE + 0x30u) | 1u << 1);   /* GPIOB clock */
    IO_WR(RCC_BASE + 0x40u, IO_RD(RCC_BASE + 0x40u) | 1u << 21);  /* I2C1 clock */
    IO_WR(GPIOB_BASE + 0x18u, (1u << PIN_SCL) | (1u << PIN_SDA));  /* released when GPIO */
    IO_WR(GPIOB_BASE + 0x04u, IO_RD(GPIOB_BASE + 0x04u) | (1u << PIN_SCL) | (1u << PIN_SDA));
    const uint32_t pull = IO_RD(GPIOB_BASE + 0x0Cu) & ~(0xFu << (2u * PIN_SCL));
    IO_WR(GPIOB_BASE + 0x0Cu, pull | 0x5u << (2u * PIN_SCL)); /* weak pull-ups: idle if unwired */
    const uint32_t afr = IO_RD(GPIOB_BASE + 0x20u) & ~(0xFFu << (4u * PIN_SCL));
    IO_WR(GPIOB_BASE + 0x20u, afr | 0x44u << (4u * PIN_SCL)); /* AF4 = I2C1 */
    pins_mode(2u);
    peripheral_setup();
    bus.step = STEP_IDLE;
}

static void finish(enum brg_i2c_result result)
{
    bus.result = result;
    bus.step = STEP_DONE;
}

static void start(void *ctx, const struct brg_i2c_transfer *t)
{
    (void)ctx;
    bus.address = t->address;
    bus.read = t->read;
    bus.data = t->data;
    bus.len = t->len;
    bus.pos = 0;
    bus.step = STEP_BUS_FREE;
    I2C_CLEAR(I2C_CR1, I2C_CR1_POS | I2C_CR1_ACK); /* not STOP: the last one may be pending */
}

/* The last receive steps: byte N-2 sits in DR, N-1 in the shift register. */
static void read_tail(uint32_t sr1)
{
    if (bus.step == STEP_READ_3 && (sr1 & I2C_SR1_BTF)) {
        I2C_CLEAR(I2C_CR1, I2C_CR1_ACK);           /* byte N will be NACKed */
        bus.data[bus.pos++] = (uint8_t)I2C_RD(I2C_DR); /* N-2: N starts */
        I2C_SET(I2C_CR1, I2C_CR1_STOP);
        bus.data[bus.pos++] = (uint8_t)I2C_RD(I2C_DR); /* N-1 */
        bus.step = STEP_READ_LAST;
    } else if (bus.step == STEP_READ_2 && (sr1 & I2C_SR1_BTF)) {
        I2C_SET(I2C_CR1, I2C_CR1_STOP);
        bus.data[bus.pos++] = (uint8_t)I2C_RD(I2C_DR);
        bus.data[bus.pos++] = (uint8_t)I2C_RD(I2C_DR);
        I2C_CLEAR(I2C_CR1, I2C_CR1_POS);
        finish(BRG_I2C_DONE);
    } else if (bus.step == STEP_READ_LAST && (sr1 & I2C_SR1_RXNE)) {
        bus.data[bus.pos++] = (uint8_t)I2C_RD(I2C_DR);
        finish(BRG_I2C_DONE);
    }
}

/* ADDR is cleared by reading SR1 (done) then SR2; for a read the ACK/POS/STOP
 * settings around that moment decide how the last byte ends. */
static void address_acknowledged(void)
{
    if (!bus.read) {
        (void)I2C_RD(I2C_SR2);
        bus.step = STEP_WRITE;
    } else if (bus.len == 1u) {
        I2C_CLEAR(I2C_CR1, I2C_CR1_ACK);
        (void)I2C_RD(I2C_SR2);
        I2C_SET(I2C_CR1, I2C_CR1_STOP);
        bus.step = STEP_READ_LAST;
    } else if (bus.len == 2u) {
        (void)I2C_RD(I2C_SR2);
        I2C_CLEAR(I2C_CR1, I2C_CR1_ACK); /* with POS: NACK the second byte */
        bus.step = STEP_READ_2;
    } else {
        (void)I2C_RD(I2C_SR2);
        bus.step = bus.len == 3u ? STEP_READ_3 : STEP_READ;
    }
}

static void step(uint32_t sr1)
{
    switch (bus.step) {
    case STEP_BUS_FREE: /* BUSY: another master, or SDA held low; STOP: the last one pending */
        if ((I2C_RD(I2C_SR2) & I2C_SR2_BUSY) || (I2C_RD(I2C_CR1) & I2C_CR1_STOP)) break;
        if (bus.read && bus.len >= 2u)
            I2C_SET(I2C_CR1, I2C_CR1_ACK | (bus.len == 2u ? I2C_CR1_POS : 0u));
        I2C_SET(I2C_CR1, I2C_CR1_START);
        bus.step = STEP_START;
        break;
    case STEP_START:
        if (!(sr1 & I2C_SR1_SB)) break;
        I2C_WR(I2C_DR, (uint32_t)bus.address << 1 | (bus.read ? 1u : 0u)); /* clears SB */
        bus.step = STEP_ADDRESS;
        break;
    case STEP_ADDRESS:
        if (sr1 & I2C_SR1_ADDR) address_acknowledged();
        break;
    case STEP_WRITE:
        if (!(sr1 & I2C_SR1_TXE)) break;
        I2C_WR(I2C_DR, bus.data[bus.pos++]);
        if (bus.pos == bus.len) bus.step = STEP_WRITE_END;
        break;
    case STEP_WRITE_END:
        if (!(sr1 & I2C_SR1_BTF)) break;
        I2C_SET(I2C_CR1, I2C_CR1_STOP);
        finish(BRG_I2C_DONE);
        break;
    case STEP_READ:
        if (!(sr1 & I2C_SR1_RXNE)) break;
        bus.data[bus.pos++] = (uint8_t)I2C_RD(I2C_DR);
        if (bus.len - bus.pos == 3u) bus.step = STEP_READ_3;
        break;
    default:
        read_tail(sr1);
        break;
    }
}

static enum brg_i2c_result poll(void *ctx)
{
    (void)ctx;
    if (bus.step == STEP_IDLE) return BRG_I2C_BUSY;
    const uint32_t sr1 = I2C_RD(I2C_SR1);
    if (sr1 & I2C_SR1_AF) { /* NAK: end with a STOP */
        I2C_WR(I2C_SR1, sr1 & ~I2C_SR1_AF);
        I2C_SET(I2C_CR1, I2C_CR1_STOP);
        finish(bus.step == STEP_ADDRESS ? BRG_I2C_NAK_ADDRESS : BRG_I2C_NAK_DATA);
    } else if (sr1 & (I2C_SR1_BERR | I2C_SR1_ARLO | I2C_SR1_OVR)) {
        I2C_WR(I2C_SR1, sr1 & ~(I2C_SR1_BERR | I2C_SR1_ARLO | I2C_SR1_OVR));
        finish(BRG_I2C_BUS_ERROR);
    } else {
        step(sr1);
    }
    if (bus.step != STEP_DONE) return BRG_I2C_BUSY;
    bus.step = STEP_IDLE;
    return bus.result;
}

static void abort_transfer(void *ctx)
{
    (void)ctx;
    peripheral_setup();
    bus.step = STEP_IDLE;
}

/* ------------------------------------------------------------ recovery pins */
static void take(void *ctx, bool gpio)
{
    (void)ctx;
    if (gpio) {
        IO_WR(GPIOB_BASE + 0x18u, (1u << PIN_SCL) | (1u << PIN_SDA)); /* released */
        pins_mode(1u);
    } else {
        pins_mode(2u);
        peripheral_setup();
    }
}

static void pin(uint32_t n, bool high)
{
    IO_WR(GPIOB_BASE + 0x18u, high ? 1u << n : 1u << (n + 16u));
}

static void scl(void *ctx, bool high)
{
    (void)ctx;
    pin(PIN_SCL, high);
}

static void sda(void *ctx, bool high)
{
    (void)ctx;
    pin(PIN_SDA, high);
}

static bool scl_read(void *ctx)
{
    (void)ctx;
    return (IO_RD(GPIOB_BASE + 0x10u) >> PIN_SCL) & 1u;
}

static bool sda_read(void *ctx)
{
    (void)ctx;
    return (IO_RD(GPIOB_BASE + 0x10u) >> PIN_SDA) & 1u;
}

/* Half an SCL period on the board's microsecond clock, and bounded in loops
 * too: a clock that does not advance (an emulator) cannot hold it. */
#define HALF_BIT_MAX_LOOPS 2000u
static void half_bit(void *ctx)
{
    (void)ctx;
    const uint64_t until = board_time_us() + (TRG_I2C_KHZ == 400u ? 2u : 5u);
    for (uint32_t i = 0; i < HALF_BIT_MAX_LOOPS && board_time_us() < until; i++) {
    }
}

const struct brg_i2c_master i2c1_master = {
    .ctx = NULL, .khz = TRG_I2C_KHZ, .start = start, .poll = poll, .abort = abort_transfer,
    .pins = {.ctx = NULL, .take = take, .scl = scl, .sda = sda, .scl_read = scl_read,
             .sda_read = sda_read, .half_bit = half_bit}};
