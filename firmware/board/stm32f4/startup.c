/* Vector table, reset handler and fault handlers (Cortex-M4F). */
#include <stdint.h>
#include <string.h>

#include "board_stm32f4.h"
#include "regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);

#define VECTORS (16u + 82u)
extern void (*const vector_table[VECTORS])(void);
/* At the start of SRAM: VTOR needs the table aligned to its size rounded up to
 * a power of two (512 bytes), which the linker script gives it. */
__attribute__((section(".ram_vectors"))) static void (*ram_vectors[VECTORS])(void);

/* Survives a reset (not zeroed): tells the next boot a fault caused it. */
#define FAULT_MARKER 0xFA17ED00u
__attribute__((section(".noinit"))) volatile uint32_t fault_marker;

void Reset_Handler(void);
void Default_Handler(void);
void HardFault_Handler(void);
void SysTick_Handler(void);
void USART1_IRQHandler(void);
void USART3_IRQHandler(void);
void EXTI0_IRQHandler(void);
void EXTI1_IRQHandler(void);
#if TRG_PULSE_TIMER
void TIM2_IRQHandler(void);
#endif

void Reset_Handler(void)
{
    /* Outputs are inputs (high impedance, pulled low on the board) until
     * outputs_init_low drives them; nothing here touches them. */
    memcpy(&_sdata, &_sidata, (size_t)((uintptr_t)&_edata - (uintptr_t)&_sdata));
    memset(&_sbss, 0, (size_t)((uintptr_t)&_ebss - (uintptr_t)&_sbss));
    /* Vectors from SRAM: a fixed exception entry time for the edge interrupt. */
    memcpy(ram_vectors, vector_table, sizeof ram_vectors);
    SCB_VTOR = (uint32_t)(uintptr_t)ram_vectors;
    SCB_CPACR |= 0xFu << 20; /* FPU: full access to CP10/CP11 */
    __asm volatile("dsb\n isb");
    (void)main();
    for (;;) {
    }
}

/* Any fault: outputs low first, remember why, reset.  The watchdog would
 * reset us too; this is faster and says why in the next BOOT event. */
void HardFault_Handler(void)
{
    outputs_force_low();
    fault_marker = FAULT_MARKER;
    SCB_AIRCR = (0x05FAu << 16) | (1u << 2);
    for (;;) {
    }
}

void Default_Handler(void) { HardFault_Handler(); }

bool startup_fault_marker_take(void);
bool startup_fault_marker_take(void)
{
    bool was = fault_marker == FAULT_MARKER;
    fault_marker = 0;
    return was;
}

/* Every slot not named below goes to Default_Handler: an unexpected interrupt
 * is treated as a fault (outputs low, reset, reported as reset cause 5). */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Woverride-init"
#pragma GCC diagnostic ignored "-Wpedantic"
__attribute__((section(".isr_vector"), used)) void (*const vector_table[VECTORS])(void) = {
    [1 ... VECTORS - 1u] = Default_Handler,
    [0] = (void (*)(void))(uintptr_t)&_estack,
    [1] = Reset_Handler,
    [2] = HardFault_Handler, /* NMI */
    [3] = HardFault_Handler,
    [4] = HardFault_Handler, /* MemManage */
    [5] = HardFault_Handler, /* BusFault */
    [6] = HardFault_Handler, /* UsageFault */
    [15] = SysTick_Handler,
    [16 + IRQ_EXTI0] = EXTI0_IRQHandler,
    [16 + IRQ_EXTI1] = EXTI1_IRQHandler,
    [16 + IRQ_USART1] = USART1_IRQHandler,
    [16 + IRQ_USART3] = USART3_IRQHandler,
#if TRG_PULSE_TIMER
    [16 + IRQ_TIM2] = TIM2_IRQHandler,
#endif
};
#pragma GCC diagnostic pop
