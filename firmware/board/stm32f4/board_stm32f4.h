/* Internal interfaces between the stm32f4 board files. */
#ifndef BOARD_STM32F4_H
#define BOARD_STM32F4_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "brg/i2c.h"
#include "trg/app.h"

/* The pulse engine, chosen at build time (CMake PACKSCAN_PULSE_ENGINE):
 *   1 timer    TIM2 output compare switches the pins (pulse_timer.c), shipped
 *   0 systick  SysTick interrupt writes GPIO BSRR (pulse_systick.c), for QEMU */
#if !defined(TRG_PULSE_TIMER) || (TRG_PULSE_TIMER != 0 && TRG_PULSE_TIMER != 1)
#error "define TRG_PULSE_TIMER as 1 (TIM2 output compare) or 0 (SysTick + BSRR)"
#endif

#define SYSCLK_HZ 168000000u
#define CYCLES_PER_US (SYSCLK_HZ / 1000000u)
#define APB1_TIMER_HZ (SYSCLK_HZ / 2u) /* APB1 = SYSCLK / 4, its timers run at twice that */

/* clock_flags reported in HELLO/BOOT/STATUS */
#define CLOCK_FLAG_HSE_MISSING 0x01u  /* ran the PLL from the internal oscillator */
#define CLOCK_FLAG_PLL_UNCONFIRMED 0x02u /* PLL lock or switch not seen in time */

/* Output pins, all on GPIOA so one BSRR write sets them together, and each on a
 * TIM2 channel (alternate function 1): PA5 = TIM2_CH1, PA2 = TIM2_CH3,
 * PA3 = TIM2_CH4.  TIM2_CH2 has no pin: it times the edge interrupts. */
#define OUT_PORT GPIOA_BASE
#define OUT_PIN_PROJECTOR 5u
#define OUT_PIN_CAMERA_A 2u
#define OUT_PIN_CAMERA_B 3u
#define OUT_TIM_CH_PROJECTOR 1u
#define OUT_TIM_CH_CAMERA_A 3u
#define OUT_TIM_CH_CAMERA_B 4u
#define EDGE_TIM_CH 2u
#define OUT_BSRR_ALL_LOW                                                                    \
    ((1u << (OUT_PIN_PROJECTOR + 16u)) | (1u << (OUT_PIN_CAMERA_A + 16u)) |                  \
     (1u << (OUT_PIN_CAMERA_B + 16u)))

extern struct trg_app app;

uint8_t clock_init(void);
uint8_t reset_cause_read(void);
void outputs_init_low(void);
/* Every output low now, from any context (fault handlers too): the TIM2
 * channels forced inactive, then the pins back to GPIO outputs driven low. */
void outputs_force_low(void);
uint32_t outputs_bsrr(uint8_t set, uint8_t clear);
#if TRG_PULSE_TIMER
/* Hands the pins to their TIM2 channels (alternate function); the channels
 * must hold the pins' current level (forced inactive) when this is called. */
void outputs_to_timer(void);
/* TIM2 channel mode (TIM_OC_*) of channel ch (1..4). */
void timer_channel_mode(uint32_t ch, uint32_t mode);
#endif

/* A USART with its interrupt-driven rings (serial.c): uart_host is USART1,
 * the trigger link; uart_bridge is USART3, the projector bridge. */
struct uart {
    uint32_t base, irq;
    volatile uint8_t *rx_buf;
    uint16_t rx_mask;
    volatile uint8_t *tx_buf;
    uint16_t tx_mask;
    volatile uint16_t rx_head, rx_tail; /* head: ISR, tail: main loop */
    volatile uint16_t tx_head, tx_tail; /* head: main loop, tail: ISR */
    volatile uint32_t rx_lost;
    uint32_t rx_lost_seen;
};
extern struct uart uart_host, uart_bridge;

void serial_init(void);
void bridge_serial_init(void);
bool uart_rx_pop(struct uart *u, uint8_t *byte);
uint32_t uart_rx_lost_take(struct uart *u);
size_t uart_tx_free(const struct uart *u);
void uart_tx_write(struct uart *u, const uint8_t *data, size_t len);
void uart_tx_pump(struct uart *u);

/* I2C1 on PB6 (SCL) / PB7 (SDA), open drain, master at TRG_I2C_KHZ (i2c1.c):
 * the bridge's brg_i2c_master, polled (never blocking, never spinning). */
void i2c1_init(void);
extern const struct brg_i2c_master i2c1_master;

void timebase_init(void);
/* Edges the engine could not place in time (0 unless the start lead is too short
 * or, timer engine, an interrupt was held off for longer than the 10 µs edge gap). */
uint32_t timebase_late_edges(void);

#endif
