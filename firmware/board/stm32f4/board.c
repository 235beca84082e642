/* STM32F405/407 board: pins, inputs, watchdog, reset cause, main loop.
 *
 *   PA5  projector trigger out (TIM2_CH1)   PA0  photo-eye in (EXTI0)
 *   PA2  camera A trigger out (TIM2_CH3)    PA1  projector trigger-out feedback (EXTI1)
 *   PA3  camera B trigger out (TIM2_CH4)    PA6/PA7  encoder A/B (TIM3 encoder mode)
 *   PA9/PA10  USART1 TX/RX to the host (trigger link)
 *   PB10/PB11 USART3 TX/RX to the host (projector bridge)
 *   PB6/PB7   I2C1 SCL/SDA to the DLPC350
 * The outputs need external pull-downs: they float until outputs_init_low. */
#include "board_stm32f4.h"
#include "brg/bridge.h"
#include "regs.h"
#include "trg/board.h"
#include "trg/version.h"

struct trg_app app;
static struct brg_bridge bridge;

static bool bridge_rx_pop(void *ctx, uint8_t *byte) { return uart_rx_pop(ctx, byte); }
static size_t bridge_tx_free(void *ctx) { return uart_tx_free(ctx); }
static void bridge_tx_write(void *ctx, const uint8_t *data, size_t len)
{
    uart_tx_write(ctx, data, len);
}
static const struct brg_serial bridge_serial = {&uart_bridge, bridge_rx_pop, bridge_tx_free,
                                                bridge_tx_write};

bool startup_fault_marker_take(void);

/* Version/identity block at a fixed place after the vector table, readable
 * from the ELF or a flash dump without running the firmware. */
struct identity {
    uint32_t magic;
    uint8_t protocol, major, minor, patch;
    uint8_t board, reserved[3];
    uint32_t build_id;
    char name[16];
};
__attribute__((section(".identity"), used)) const struct identity trg_identity = {
    0x31475254u, /* "TRG1" */
    TRG_PROTOCOL_VERSION, TRG_FW_MAJOR, TRG_FW_MINOR, TRG_FW_PATCH,
    TRG_BOARD_STM32F4, {0, 0, 0}, TRG_BUILD_ID, "packscan-trg"};

#define EYE_RING 16u
static volatile struct { uint8_t level; uint64_t t_us; } eye_ring[EYE_RING];
static volatile uint8_t eye_head, eye_tail;

uint8_t reset_cause_read(void)
{
    const uint32_t csr = RCC_CSR;
    uint8_t cause = TRG_RESET_UNKNOWN;
    if (csr & RCC_CSR_PORRSTF) cause = TRG_RESET_POWER_ON;
    else if (csr & RCC_CSR_BORRSTF) cause = TRG_RESET_BROWN_OUT;
    else if (csr & (RCC_CSR_IWDGRSTF | RCC_CSR_WWDGRSTF)) cause = TRG_RESET_WATCHDOG;
    else if (csr & RCC_CSR_LPWRRSTF) cause = TRG_RESET_LOW_POWER;
    else if (csr & RCC_CSR_SFTRSTF) cause = TRG_RESET_SOFTWARE;
    else if (csr & RCC_CSR_PINRSTF) cause = TRG_RESET_PIN;
    if (startup_fault_marker_take()) cause = TRG_RESET_FAULT;
    RCC_CSR |= RCC_CSR_RMVF;
    return cause;
}

static void inputs_init(void)
{
    RCC_AHB1ENR |= 1u << 0;   /* GPIOA */
    RCC_APB2ENR |= 1u << 14;  /* SYSCFG */
    RCC_APB1ENR |= 1u << 1;   /* TIM3 */
    /* PA0, PA1 inputs with pull-downs; PA6/PA7 AF2 (TIM3 CH1/CH2). */
    GPIO_MODER(GPIOA_BASE) &= ~0xFu;
    GPIO_PUPDR(GPIOA_BASE) = (GPIO_PUPDR(GPIOA_BASE) & ~0xFu) | 0xAu;
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 12)) | (0xAu << 12);
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~(0xFFu << 24)) | (0x22u << 24);
    SYSCFG_EXTICR1 &= ~0xFFu; /* EXTI0/1 from port A */
    EXTI_RTSR |= 0x3u;
    EXTI_FTSR |= 0x1u; /* photo-eye: both edges; feedback: rising only */
    EXTI_IMR |= 0x3u;
    nvic_enable(IRQ_EXTI0, 0x10u);
    nvic_enable(IRQ_EXTI1, 0x10u);
    TIM3_ARR = 0xFFFFu;
    TIM3_CCMR1 = 0x0101u; /* CC1S = TI1, CC2S = TI2 */
    TIM3_SMCR = 0x3u;     /* encoder mode 3: count on both inputs */
    TIM3_CR1 = 1u;
}

#define WATCHDOG_KICK_US 50000u /* against a ~250 ms timeout */

static void watchdog_start(void)
{
    IWDG_KR = 0xCCCCu; /* start (LSI ~32 kHz) */
    IWDG_KR = 0x5555u; /* unlock PR/RLR */
    IWDG_PR = 3u;      /* /32: ~1 kHz */
    IWDG_RLR = 250u;   /* ~250 ms */
    IWDG_KR = 0xAAAAu;
}

void EXTI0_IRQHandler(void)
{
    EXTI_PR = 1u << 0;
    const uint8_t next = (uint8_t)((eye_head + 1u) % EYE_RING);
    if (next == eye_tail) return; /* the main loop is behind: debounce copes */
    eye_ring[eye_head].level = (uint8_t)(GPIO_IDR(GPIOA_BASE) & 1u);
    eye_ring[eye_head].t_us = board_time_us();
    eye_head = next;
}

void EXTI1_IRQHandler(void)
{
    EXTI_PR = 1u << 1;
    trg_app_feedback_edge(&app);
}

int32_t board_encoder_position(void)
{
    /* 16-bit hardware counter extended in software; polled often enough
     * (every main-loop pass, at least each millisecond) not to miss a wrap. */
    static uint16_t last;
    static int32_t position;
    const uint16_t now = (uint16_t)TIM3_CNT;
    position = (int32_t)((uint32_t)position + (uint32_t)(int32_t)(int16_t)(uint16_t)(now - last));
    last = now;
    return position;
}

bool board_sim_input(uint8_t photo_eye, int32_t encoder_delta)
{
    (void)photo_eye;
    (void)encoder_delta;
    return false; /* real inputs only */
}

int main(void)
{
    outputs_init_low();
    const uint8_t cause = reset_cause_read();
    const uint8_t clock_flags = clock_init();
    serial_init();
    bridge_serial_init();
    inputs_init();
    timebase_init();
    i2c1_init();
    watchdog_start();
    trg_app_init(&app, &(struct trg_board_info){TRG_BOARD_STM32F4, cause, clock_flags, TRG_BUILD_ID},
                 (uint8_t)(GPIO_IDR(GPIOA_BASE) & 1u));
    brg_bridge_init(&bridge, &bridge_serial, &i2c1_master,
                    &(struct brg_info){TRG_BOARD_STM32F4, DLPC350_I2C_ADDRESS, TRG_BUILD_ID});
    uint64_t last_kick_us = 0;
    for (;;) {
        const uint64_t now_us = board_time_us();
        if (now_us - last_kick_us >= WATCHDOG_KICK_US) {
            IWDG_KR = 0xAAAAu;
            last_kick_us = now_us;
        }
        uint8_t byte;
        while (uart_rx_pop(&uart_host, &byte)) trg_app_rx_byte(&app, byte);
        trg_app_rx_lost(&app, uart_rx_lost_take(&uart_host));
        while (eye_tail != eye_head) {
            trg_app_photo_eye(&app, eye_ring[eye_tail].level, eye_ring[eye_tail].t_us);
            eye_tail = (uint8_t)((eye_tail + 1u) % EYE_RING);
        }
        (void)board_encoder_position();
        trg_app_poll(&app);
        uart_tx_pump(&uart_host);
        /* The projector bridge: a bounded step, never a wait (brg/bridge.h). */
        brg_bridge_poll(&bridge, now_us);
        uart_tx_pump(&uart_bridge);
        if (!trg_app_busy_polling(&app) && !brg_bridge_busy(&bridge))
            wait_for_interrupt(); /* SysTick wakes us each ms */
    }
}
