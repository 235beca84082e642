/* The board's two serial ports, 8N1, interrupt-driven ring buffers:
 *   USART1 on PA9 (TX) / PA10 (RX), 115200: the host's trigger link;
 *   USART3 on PB10 (TX) / PB11 (RX), TRG_BRIDGE_BAUD: the projector bridge.
 * Separate ports so projector traffic never delays a FRAME event. */
#include "board_stm32f4.h"
#include "regs.h"
#include "trg/board.h"

#define HOST_BAUD 115200u
#ifndef TRG_BRIDGE_BAUD
#define TRG_BRIDGE_BAUD 115200u
#endif
#define APB2_HZ (SYSCLK_HZ / 2u)
#define APB1_HZ (SYSCLK_HZ / 4u)

/* Ring sizes are powers of two.  The bridge's receive ring holds a maximal
 * frame (519 bytes); its answers are 27 bytes at most. */
static volatile uint8_t host_rx[256], host_tx[512], bridge_rx[1024], bridge_tx[64];

struct uart uart_host = {.base = USART1_BASE, .irq = IRQ_USART1,
                         .rx_buf = host_rx, .rx_mask = sizeof host_rx - 1u,
                         .tx_buf = host_tx, .tx_mask = sizeof host_tx - 1u};
struct uart uart_bridge = {.base = USART3_BASE, .irq = IRQ_USART3,
                           .rx_buf = bridge_rx, .rx_mask = sizeof bridge_rx - 1u,
                           .tx_buf = bridge_tx, .tx_mask = sizeof bridge_tx - 1u};

static void uart_start(struct uart *u, uint32_t clock_hz, uint32_t baud)
{
    USART_BRR(u->base) = (clock_hz + baud / 2u) / baud;
    USART_CR1(u->base) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    nvic_enable(u->irq, 0x20u);
}

void serial_init(void)
{
    RCC_AHB1ENR |= 1u << 0;  /* GPIOA */
    RCC_APB2ENR |= 1u << 4;  /* USART1 */
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 18)) | (0xAu << 18);
    GPIO_AFRH(GPIOA_BASE) = (GPIO_AFRH(GPIOA_BASE) & ~0xFF0u) | (7u << 4) | (7u << 8);
    GPIO_PUPDR(GPIOA_BASE) |= 1u << 20; /* RX pull-up: an unplugged cable reads idle */
    uart_start(&uart_host, APB2_HZ, HOST_BAUD);
}

void bridge_serial_init(void)
{
    RCC_AHB1ENR |= 1u << 1;  /* GPIOB */
    RCC_APB1ENR |= 1u << 18; /* USART3 */
    GPIO_MODER(GPIOB_BASE) = (GPIO_MODER(GPIOB_BASE) & ~(0xFu << 20)) | (0xAu << 20);
    GPIO_AFRH(GPIOB_BASE) = (GPIO_AFRH(GPIOB_BASE) & ~0xFF00u) | (7u << 8) | (7u << 12);
    GPIO_PUPDR(GPIOB_BASE) = (GPIO_PUPDR(GPIOB_BASE) & ~(3u << 22)) | (1u << 22);
    uart_start(&uart_bridge, APB1_HZ, TRG_BRIDGE_BAUD);
}

static void tx_next_byte(struct uart *u)
{
    USART_DR(u->base) = u->tx_buf[u->tx_tail];
    u->tx_tail = (uint16_t)((u->tx_tail + 1u) & u->tx_mask);
}

static void uart_isr(struct uart *u)
{
    const uint32_t sr = USART_SR(u->base);
    if (sr & (USART_SR_RXNE | USART_SR_ORE)) {
        const uint8_t byte = (uint8_t)USART_DR(u->base); /* also clears ORE */
        if (sr & USART_SR_ORE) u->rx_lost = u->rx_lost + 1u;
        const uint16_t next = (uint16_t)((u->rx_head + 1u) & u->rx_mask);
        if (next == u->rx_tail) {
            u->rx_lost = u->rx_lost + 1u;
        } else {
            u->rx_buf[u->rx_head] = byte;
            u->rx_head = next;
        }
    }
    if ((USART_CR1(u->base) & USART_CR1_TXEIE) && (sr & USART_SR_TXE)) {
        if (u->tx_tail == u->tx_head) {
            USART_CR1(u->base) &= ~USART_CR1_TXEIE;
        } else {
            tx_next_byte(u);
        }
    }
}

void USART1_IRQHandler(void) { uart_isr(&uart_host); }
void USART3_IRQHandler(void) { uart_isr(&uart_bridge); }

/* Feeds the transmitter from the main loop while it is ready.  On silicon
 * this starts a burst that the TXE interrupt continues; in emulators that
 * model no TXE interrupt (QEMU), it sends everything, since TXE never clears
 * there.  The port's interrupt alone is masked meanwhile: the pulse engine's is not. */
void uart_tx_pump(struct uart *u)
{
    nvic_mask(u->irq);
    while (u->tx_tail != u->tx_head && (USART_SR(u->base) & USART_SR_TXE)) tx_next_byte(u);
    nvic_unmask(u->irq);
}

bool uart_rx_pop(struct uart *u, uint8_t *byte)
{
    if (u->rx_tail == u->rx_head) return false;
    *byte = u->rx_buf[u->rx_tail];
    u->rx_tail = (uint16_t)((u->rx_tail + 1u) & u->rx_mask);
    return true;
}

/* Bytes lost since the last call (the ISR only ever increments rx_lost). */
uint32_t uart_rx_lost_take(struct uart *u)
{
    const uint32_t total = u->rx_lost;
    const uint32_t n = total - u->rx_lost_seen;
    u->rx_lost_seen = total;
    return n;
}

size_t uart_tx_free(const struct uart *u)
{
    return (size_t)((u->tx_tail - u->tx_head - 1u) & u->tx_mask);
}

void uart_tx_write(struct uart *u, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        const uint16_t next = (uint16_t)((u->tx_head + 1u) & u->tx_mask);
        if (next == u->tx_tail) break; /* caller checked uart_tx_free */
        u->tx_buf[u->tx_head] = data[i];
        u->tx_head = next;
    }
    USART_CR1(u->base) |= USART_CR1_TXEIE;
    uart_tx_pump(u);
}

size_t board_tx_free(void) { return uart_tx_free(&uart_host); }
void board_tx_write(const uint8_t *data, size_t len) { uart_tx_write(&uart_host, data, len); }
