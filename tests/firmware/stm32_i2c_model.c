/* The STM32F4 I2C peripheral model (see stm32_i2c_model.h). */
#include "stm32_i2c_model.h"

#include <string.h>

#include "regs.h"

struct stm32_i2c_model model;

static bool sda_stuck(void) { return model.stuck_clocks != 0u; }

void peripheral_reset(void)
{
    model.cr1 = model.cr2 = model.ccr = model.trise = model.sr1 = 0;
    model.sr2 = sda_stuck() ? I2C_SR2_BUSY : 0u; /* a held SDA looks like a busy bus */
    model.phase = P_IDLE;
    model.dr_full = model.shift_busy = model.rx_dr_full = model.rx_shift_full = model.rx_done = false;
}

void model_reset(const struct sim_i2c_target *target)
{
    memset(&model, 0, sizeof model);
    model.target = target;
    model.odr = (1u << SCL_PIN) | (1u << SDA_PIN);
    peripheral_reset();
}

static void generate_stop(void)
{
    if (model.phase != P_IDLE) model.target->stop(model.target->ctx);
    model.stops++;
    model.cr1 &= ~(I2C_CR1_STOP | I2C_CR1_START);
    model.sr1 = 0;
    model.sr2 = sda_stuck() ? I2C_SR2_BUSY : 0u;
    model.phase = P_IDLE;
    model.dr_full = model.shift_busy = model.rx_dr_full = model.rx_shift_full = model.rx_done = false;
}

static uint32_t sr1_now(void)
{
    uint32_t sr1 = model.sr1 & ~(I2C_SR1_TXE | I2C_SR1_BTF | I2C_SR1_RXNE);
    if (model.phase == P_TX) {
        if (!model.dr_full) sr1 |= I2C_SR1_TXE;
        if (!model.dr_full && !model.shift_busy && model.data_bytes) sr1 |= I2C_SR1_BTF;
    }
    if (model.phase == P_RX) {
        if (model.rx_dr_full) sr1 |= I2C_SR1_RXNE;
        if (model.rx_dr_full && model.rx_shift_full) sr1 |= I2C_SR1_BTF;
    }
    return sr1;
}

void model_tick(void)
{
    if (model.dead) return;
    if (model.stretch_left) { /* the target holds SCL low */
        model.stretch_left--;
        return;
    }
    if ((model.cr1 & I2C_CR1_START) && !(model.sr2 & I2C_SR2_BUSY) && model.phase == P_IDLE) {
        model.cr1 &= ~I2C_CR1_START;
        model.sr1 |= I2C_SR1_SB;
        model.sr2 |= I2C_SR2_BUSY | 1u; /* MSL */
        model.starts++;
        return;
    }
    switch (model.phase) {
    case P_ADDRESS:
        if (model.lose_arbitration) {
            model.lose_arbitration = false;
            model.sr1 |= I2C_SR1_ARLO;
            model.sr2 = 0;
            model.phase = P_IDLE;
            return;
        }
        if (model.nak_address || !model.target->address(model.target->ctx, model.reading)) {
            model.sr1 |= I2C_SR1_AF;
            model.phase = P_NAKED;
        } else {
            model.sr1 |= I2C_SR1_ADDR;
            model.phase = P_ADDRESSED;
        }
        return;
    case P_TX:
        if (model.shift_busy) { /* the byte in the shift register reaches the target */
            model.shift_busy = false;
            model.data_bytes++;
            const bool refused = model.nak_data_at == model.data_bytes;
            if (!model.target->write(model.target->ctx, model.shift) || refused) {
                model.sr1 |= I2C_SR1_AF;
                model.phase = P_NAKED;
                return;
            }
            model.stretch_left = model.stretch_ticks;
        }
        if (model.dr_full) {
            model.shift = model.dr;
            model.dr_full = false;
            model.shift_busy = true;
        } else if (model.cr1 & I2C_CR1_STOP) {
            generate_stop();
        }
        return;
    case P_RX:
        if (model.rx_done) {
            if (model.cr1 & I2C_CR1_STOP) generate_stop();
            return;
        }
        if (model.rx_shift_full) return; /* BTF: SCL stretched until DR is read */
        {
            const uint8_t b = model.target->read(model.target->ctx);
            model.reads++;
            bool ack;
            if (model.cr1 & I2C_CR1_POS) {
                ack = model.ack_next;
                model.ack_next = (model.cr1 & I2C_CR1_ACK) != 0u;
            } else {
                ack = (model.cr1 & I2C_CR1_ACK) != 0u;
            }
            if (ack) model.acks++;
            else model.naks++, model.rx_done = true;
            if (!model.rx_dr_full) model.rx_dr = b, model.rx_dr_full = true;
            else model.rx_shift = b, model.rx_shift_full = true;
            model.stretch_left = model.stretch_ticks;
        }
        return;
    case P_NAKED:
        if (model.cr1 & I2C_CR1_STOP) generate_stop();
        return;
    default:
        if (model.cr1 & I2C_CR1_STOP) generate_stop();
        return;
    }
}

static uint32_t gpio_idr(void)
{
    uint32_t idr = model.odr & ((1u << SCL_PIN) | (1u << SDA_PIN));
    if (sda_stuck()) idr &= ~(1u << SDA_PIN);
    return idr;
}

uint32_t i2c_model_read(uintptr_t addr)
{
    if (model.dead) return 0;
    switch (addr) {
    case I2C1_BASE + I2C_CR1: return model.cr1;
    case I2C1_BASE + I2C_CR2: return model.cr2;
    case I2C1_BASE + I2C_SR1: model.sr1_read = true; return sr1_now();
    case I2C1_BASE + I2C_SR2:
        if ((model.sr1 & I2C_SR1_ADDR) && model.sr1_read) { /* SR1 then SR2: ADDR cleared */
            model.sr1 &= ~I2C_SR1_ADDR;
            model.phase = model.reading ? P_RX : P_TX;
            model.ack_next = (model.cr1 & I2C_CR1_ACK) != 0u;
            model.data_bytes = 0;
        }
        model.sr1_read = false;
        return model.sr2;
    case I2C1_BASE + I2C_DR: {
        const uint8_t v = model.rx_dr;
        if (model.rx_dr_full) {
            model.rx_dr_full = false;
            if (model.rx_shift_full) model.rx_dr = model.rx_shift, model.rx_dr_full = true, model.rx_shift_full = false;
        }
        return v;
    }
    case GPIOB_BASE + GPIO_MODER_OFF: return model.moder;
    case GPIOB_BASE + GPIO_IDR_OFF: return gpio_idr();
    default: return model.other_gpio[(addr >> 2) & 7u];
    }
}

static void gpio_bsrr(uint32_t v)
{
    const bool gpio = ((model.moder >> (2u * SCL_PIN)) & 3u) == 1u;
    const uint32_t before = model.odr;
    model.odr = (model.odr | (v & 0xFFFFu)) & ~(v >> 16);
    if (gpio && !(before & (1u << SCL_PIN)) && (model.odr & (1u << SCL_PIN))) {
        model.scl_pulses++;
        if (model.stuck_clocks && model.stuck_clocks != UINT32_MAX) model.stuck_clocks--;
    }
}

void i2c_model_write(uintptr_t addr, uint32_t value)
{
    if (model.dead) return;
    switch (addr) {
    case I2C1_BASE + I2C_CR1:
        if (value & I2C_CR1_SWRST) {
            model.swrsts++;
            peripheral_reset();
            model.cr1 = value;
            return;
        }
        model.cr1 = value;
        return;
    case I2C1_BASE + I2C_CR2: model.cr2 = value; return;
    case I2C1_BASE + I2C_CCR: model.ccr = value; return;
    case I2C1_BASE + I2C_TRISE: model.trise = value; return;
    case I2C1_BASE + I2C_SR1: /* rc_w0 error flags */
        model.sr1 &= value | ~(I2C_SR1_AF | I2C_SR1_BERR | I2C_SR1_ARLO | I2C_SR1_OVR);
        return;
    case I2C1_BASE + I2C_DR:
        if ((model.sr1 & I2C_SR1_SB) && model.sr1_read) { /* SR1 then DR: the address */
            model.sr1 &= ~I2C_SR1_SB;
            model.reading = value & 1u;
            model.phase = P_ADDRESS;
        } else if (model.phase == P_TX) {
            model.dr = (uint8_t)value;
            model.dr_full = true;
        }
        model.sr1_read = false;
        return;
    case GPIOB_BASE + GPIO_MODER_OFF: model.moder = value; return;
    case GPIOB_BASE + GPIO_BSRR_OFF: gpio_bsrr(value); return;
    default: model.other_gpio[(addr >> 2) & 7u] = value; return;
    }
}

