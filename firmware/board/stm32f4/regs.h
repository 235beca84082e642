/* STM32F405/407 register map: only the peripherals this board uses, written
 * from RM0090 (no vendor headers). */
#ifndef STM32F4_REGS_H
#define STM32F4_REGS_H
#include <stdint.h>

#ifdef TRG_HOST_REGS /* host tests of the board code: registers in a table */
volatile uint32_t *trg_host_reg(uintptr_t addr);
#define REG32(addr) (*trg_host_reg((uintptr_t)(addr)))
#else
#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))
#endif

/* RCC */
#define RCC_BASE 0x40023800u
#define RCC_CR REG32(RCC_BASE + 0x00u)
#define RCC_PLLCFGR REG32(RCC_BASE + 0x04u)
#define RCC_CFGR REG32(RCC_BASE + 0x08u)
#define RCC_AHB1ENR REG32(RCC_BASE + 0x30u)
#define RCC_APB1ENR REG32(RCC_BASE + 0x40u)
#define RCC_APB2ENR REG32(RCC_BASE + 0x44u)
#define RCC_APB1RSTR REG32(RCC_BASE + 0x20u)
#define RCC_CSR REG32(RCC_BASE + 0x74u)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_CFGR_SW_PLL 0x2u
#define RCC_CFGR_SWS_MASK (0x3u << 2)
#define RCC_CFGR_SWS_PLL (0x2u << 2)
#define RCC_CSR_RMVF (1u << 24)
#define RCC_CSR_BORRSTF (1u << 25)
#define RCC_CSR_PINRSTF (1u << 26)
#define RCC_CSR_PORRSTF (1u << 27)
#define RCC_CSR_SFTRSTF (1u << 28)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_WWDGRSTF (1u << 30)
#define RCC_CSR_LPWRRSTF (1u << 31)

/* Flash interface */
#define FLASH_ACR REG32(0x40023C00u)

/* GPIO ports */
#define GPIOA_BASE 0x40020000u
#define GPIOB_BASE 0x40020400u
#define GPIOC_BASE 0x40020800u
#define GPIO_MODER(b) REG32((b) + 0x00u)
#define GPIO_OTYPER(b) REG32((b) + 0x04u)
#define GPIO_OSPEEDR(b) REG32((b) + 0x08u)
#define GPIO_PUPDR(b) REG32((b) + 0x0Cu)
#define GPIO_IDR(b) REG32((b) + 0x10u)
#define GPIO_ODR(b) REG32((b) + 0x14u)
#define GPIO_BSRR(b) REG32((b) + 0x18u)
#define GPIO_AFRL(b) REG32((b) + 0x20u)
#define GPIO_AFRH(b) REG32((b) + 0x24u)

/* USART1 (host trigger link, APB2) and USART3 (projector bridge, APB1) */
#define USART1_BASE 0x40011000u
#define USART3_BASE 0x40004800u
#define USART_SR(b) REG32((b) + 0x00u)
#define USART_DR(b) REG32((b) + 0x04u)
#define USART_BRR(b) REG32((b) + 0x08u)
#define USART_CR1(b) REG32((b) + 0x0Cu)
#define USART_SR_ORE (1u << 3)
#define USART_SR_RXNE (1u << 5)
#define USART_SR_TXE (1u << 7)
#define USART_CR1_RE (1u << 2)
#define USART_CR1_TE (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_TXEIE (1u << 7)
#define USART_CR1_UE (1u << 13)

/* I2C1 (to the DLPC350), offsets from I2C1_BASE; RM0090 section 27.6 */
#define I2C1_BASE 0x40005400u
#define I2C_CR1 0x00u
#define I2C_CR2 0x04u
#define I2C_DR 0x10u
#define I2C_SR1 0x14u
#define I2C_SR2 0x18u
#define I2C_CCR 0x1Cu
#define I2C_TRISE 0x20u
#define I2C_CR1_PE (1u << 0)
#define I2C_CR1_START (1u << 8)
#define I2C_CR1_STOP (1u << 9)
#define I2C_CR1_ACK (1u << 10)
#define I2C_CR1_POS (1u << 11)
#define I2C_CR1_SWRST (1u << 15)
#define I2C_SR1_SB (1u << 0)
#define I2C_SR1_ADDR (1u << 1)
#define I2C_SR1_BTF (1u << 2)
#define I2C_SR1_RXNE (1u << 6)
#define I2C_SR1_TXE (1u << 7)
#define I2C_SR1_BERR (1u << 8)
#define I2C_SR1_ARLO (1u << 9)
#define I2C_SR1_AF (1u << 10)
#define I2C_SR1_OVR (1u << 11)
#define I2C_SR2_BUSY (1u << 1)
#define I2C_CCR_FS (1u << 15)

/* EXTI and SYSCFG */
#define EXTI_IMR REG32(0x40013C00u)
#define EXTI_RTSR REG32(0x40013C08u)
#define EXTI_FTSR REG32(0x40013C0Cu)
#define EXTI_PR REG32(0x40013C14u)
#define SYSCFG_EXTICR1 REG32(0x40013808u)

/* TIM2 (32-bit: the microsecond clock and, in the timer pulse engine, the outputs) */
#define TIM2_BASE 0x40000000u
#define TIM2_CR1 REG32(TIM2_BASE + 0x00u)
#define TIM2_DIER REG32(TIM2_BASE + 0x0Cu)
#define TIM2_SR REG32(TIM2_BASE + 0x10u)
#define TIM2_EGR REG32(TIM2_BASE + 0x14u)
#define TIM2_CCMR1 REG32(TIM2_BASE + 0x18u)
#define TIM2_CCMR2 REG32(TIM2_BASE + 0x1Cu)
#define TIM2_CCER REG32(TIM2_BASE + 0x20u)
#define TIM2_CNT REG32(TIM2_BASE + 0x24u)
#define TIM2_PSC REG32(TIM2_BASE + 0x28u)
#define TIM2_ARR REG32(TIM2_BASE + 0x2Cu)
#define TIM2_CCR(ch) REG32(TIM2_BASE + 0x30u + 4u * (ch)) /* ch 1..4 */
#define TIM_CR1_CEN (1u << 0)
#define TIM_CR1_URS (1u << 2) /* only an overflow sets UIF (not UG) */
#define TIM_SR_UIF (1u << 0)
#define TIM_SR_CCIF(ch) (1u << (ch))  /* also DIER CCxIE and EGR CCxG */
#define TIM_EGR_UG (1u << 0)
#define TIM_CCER_CCE(ch) (1u << (4u * ((ch) - 1u)))
/* Output-compare modes (OCxM in CCMR1/CCMR2). */
#define TIM_OC_FROZEN 0x0u
#define TIM_OC_ACTIVE_ON_MATCH 0x1u
#define TIM_OC_INACTIVE_ON_MATCH 0x2u
#define TIM_OC_FORCE_INACTIVE 0x4u
#define TIM_OC_FORCE_ACTIVE 0x5u

/* TIM3 (quadrature encoder) */
#define TIM3_BASE 0x40000400u
#define TIM3_CR1 REG32(TIM3_BASE + 0x00u)
#define TIM3_SMCR REG32(TIM3_BASE + 0x08u)
#define TIM3_CCMR1 REG32(TIM3_BASE + 0x18u)
#define TIM3_CCER REG32(TIM3_BASE + 0x20u)
#define TIM3_CNT REG32(TIM3_BASE + 0x24u)
#define TIM3_ARR REG32(TIM3_BASE + 0x2Cu)

/* Independent watchdog */
#define IWDG_KR REG32(0x40003000u)
#define IWDG_PR REG32(0x40003004u)
#define IWDG_RLR REG32(0x40003008u)

/* Cortex-M4 core */
#define SYST_CSR REG32(0xE000E010u)
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define SYST_CSR_ENABLE (1u << 0)
#define SYST_CSR_TICKINT (1u << 1)
#define SYST_CSR_CLKSOURCE (1u << 2)
#define SCB_ICSR REG32(0xE000ED04u)
#define SCB_ICSR_PENDSTSET (1u << 26)
#define SCB_VTOR REG32(0xE000ED08u)
#define SCB_AIRCR REG32(0xE000ED0Cu)
#define SCB_SHPR3 REG32(0xE000ED20u)
#define SCB_CPACR REG32(0xE000ED88u)
#define NVIC_ISER(n) REG32(0xE000E100u + 4u * (n))
#define NVIC_ICER(n) REG32(0xE000E180u + 4u * (n))
#define NVIC_IPR_WORD(n) REG32(0xE000E400u + 4u * (n)) /* priorities of irq 4n..4n+3 */

#define IRQ_EXTI0 6u
#define IRQ_EXTI1 7u
#define IRQ_TIM2 28u
#define IRQ_USART1 37u
#define IRQ_USART3 39u

/* Called from init code only (read-modify-write of a priority word). */
static inline void nvic_enable(uint32_t irq, uint8_t priority)
{
    const uint32_t shift = 8u * (irq % 4u);
    NVIC_IPR_WORD(irq / 4u) =
        (NVIC_IPR_WORD(irq / 4u) & ~(0xFFu << shift)) | ((uint32_t)priority << shift);
    NVIC_ISER(irq / 32u) = 1u << (irq % 32u);
}

static inline void nvic_mask(uint32_t irq) { NVIC_ICER(irq / 32u) = 1u << (irq % 32u); }
static inline void nvic_unmask(uint32_t irq) { NVIC_ISER(irq / 32u) = 1u << (irq % 32u); }

/* Code copied to SRAM at boot: runs with zero wait states, so its timing does
 * not depend on the flash accelerator's cache. */
#ifdef TRG_HOST_REGS
#define RAMFUNC
#else
#define RAMFUNC __attribute__((section(".ramfunc"), noinline))
#endif

#ifdef TRG_HOST_REGS
static inline void irq_disable(void) {}
static inline void irq_enable(void) {}
static inline void wait_for_interrupt(void) {}
#else
static inline void irq_disable(void) { __asm volatile("cpsid i" ::: "memory"); }
static inline void irq_enable(void) { __asm volatile("cpsie i" ::: "memory"); }
static inline void wait_for_interrupt(void) { __asm volatile("wfi"); }
#endif

#endif
