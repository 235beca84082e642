# STM32F405/407 firmware image (cross build only).
#   PACKSCAN_PULSE_ENGINE=timer    TIM2 output compare drives the pins: the shipped
#                                  image (default)
#   PACKSCAN_PULSE_ENGINE=systick  SysTick interrupt writes GPIO BSRR: the image QEMU
#                                  runs (QEMU 7.2 has no usable TIM2)
set(PACKSCAN_PULSE_ENGINE timer CACHE STRING "Pulse engine: timer (shipped) or systick (QEMU)")
set_property(CACHE PACKSCAN_PULSE_ENGINE PROPERTY STRINGS timer systick)
if(PACKSCAN_PULSE_ENGINE STREQUAL "timer")
  set(TRG_PULSE_TIMER 1)
elseif(PACKSCAN_PULSE_ENGINE STREQUAL "systick")
  set(TRG_PULSE_TIMER 0)
else()
  message(FATAL_ERROR "PACKSCAN_PULSE_ENGINE=${PACKSCAN_PULSE_ENGINE}: must be timer or systick")
endif()

# The projector bridge: I2C1 speed to the DLPC350 and USART3 speed to the host.
set(PACKSCAN_I2C_KHZ 100 CACHE STRING "Bridge I2C1 speed: 100 or 400 kHz")
set_property(CACHE PACKSCAN_I2C_KHZ PROPERTY STRINGS 100 400)
set(PACKSCAN_BRIDGE_BAUD 115200 CACHE STRING "Bridge USART3 speed (projector.baudrate)")

add_executable(packscan-trigger.elf
  board.c clock.c i2c1.c outputs.c serial.c startup.c pulse_${PACKSCAN_PULSE_ENGINE}.c)
target_compile_definitions(packscan-trigger.elf PRIVATE TRG_PULSE_TIMER=${TRG_PULSE_TIMER}
  TRG_I2C_KHZ=${PACKSCAN_I2C_KHZ}u TRG_BRIDGE_BAUD=${PACKSCAN_BRIDGE_BAUD}u)
target_link_libraries(packscan-trigger.elf PRIVATE trg_core)
target_compile_options(packscan-trigger.elf PRIVATE ${TRG_WARNINGS})
target_link_options(packscan-trigger.elf PRIVATE
  -T${CMAKE_CURRENT_SOURCE_DIR}/stm32f4.ld
  -Wl,-Map=${CMAKE_BINARY_DIR}/packscan-trigger.map)
set_target_properties(packscan-trigger.elf PROPERTIES LINK_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/stm32f4.ld)
add_custom_command(TARGET packscan-trigger.elf POST_BUILD
  COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:packscan-trigger.elf>
          ${CMAKE_BINARY_DIR}/packscan-trigger.bin)
