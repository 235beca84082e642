/* A model of the STM32F4 I2C peripheral (RM0090 section 27: SB/ADDR/TXE/BTF/RXNE
 * and their clearing sequences, ACK and POS, START/STOP, AF/ARLO, SWRST) and of GPIOB
 * for the bus recovery, behind i2c1.c's IO_RD/IO_WR (TRG_HOST_I2C_MODEL), with a
 * target that can NAK, stretch the clock, hold SDA low or lose arbitration. */
#ifndef STM32_I2C_MODEL_H
#define STM32_I2C_MODEL_H
#include <stdbool.h>
#include <stdint.h>

#include "sim_i2c.h"

#define GPIO_MODER_OFF 0x00u
#define GPIO_IDR_OFF 0x10u
#define GPIO_BSRR_OFF 0x18u
#define SCL_PIN 6u
#define SDA_PIN 7u

enum phase { P_IDLE, P_ADDRESS, P_ADDRESSED, P_TX, P_RX, P_NAKED };

struct stm32_i2c_model {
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
    unsigned starts, stops, scl_pulses, reads, acks, naks, swrsts;
};

extern struct stm32_i2c_model model;

/* Everything idle, SDA as the fault says; the target behind the bus. */
void model_reset(const struct sim_i2c_target *target);
/* The peripheral after SWRST (a stuck SDA keeps BUSY set). */
void peripheral_reset(void);
/* One byte time on the bus. */
void model_tick(void);
uint32_t i2c_model_read(uintptr_t addr);
void i2c_model_write(uintptr_t addr, uint32_t value);

#endif
