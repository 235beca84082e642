# cmocka unit tests of the portable core (built from firmware/CMakeLists.txt).
find_library(CMOCKA_LIB cmocka REQUIRED)
find_path(CMOCKA_INCLUDE cmocka.h REQUIRED)

add_library(trg_fake_board STATIC fake_board.c)
target_link_libraries(trg_fake_board PUBLIC trg_core ${CMOCKA_LIB})
target_include_directories(trg_fake_board PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMOCKA_INCLUDE})
target_compile_options(trg_fake_board PRIVATE ${TRG_WARNINGS})

set(TRG_TEST_SUITES test_framing test_commands test_sequencer test_debounce_queue test_vectors)
foreach(suite ${TRG_TEST_SUITES})
  add_executable(${suite} ${suite}.c)
  target_link_libraries(${suite} PRIVATE trg_fake_board)
  target_compile_options(${suite} PRIVATE ${TRG_WARNINGS})
  add_test(NAME ${suite} COMMAND ${suite})
endforeach()
target_compile_definitions(test_vectors PRIVATE
  TRG_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/../vectors/trigger_frames.json")

# The projector bridge: framing against the shared vectors; the forwarding
# state machine and the I2C layer against the posix board's simulated bus and
# DLPC350 (fault injection: NAK, clock stretching, stuck SDA, bus errors).
foreach(suite test_bridge_link test_bridge_i2c)
  add_executable(${suite} ${suite}.c bridge_rig.c)
  target_link_libraries(${suite} PRIVATE trg_posix_sim ${CMOCKA_LIB})
  target_include_directories(${suite} PRIVATE ${CMOCKA_INCLUDE})
  target_compile_options(${suite} PRIVATE ${TRG_WARNINGS})
  add_test(NAME ${suite} COMMAND ${suite})
endforeach()
target_compile_definitions(test_bridge_link PRIVATE
  BRG_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/../vectors/projector_frames.json")

# The STM32 board's two pulse engines and its outputs, on the host with the
# registers in a table: SysTick + BSRR (the QEMU image) and TIM2 output compare
# (the shipped image).
set(TRG_STM32_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../firmware/board/stm32f4)
foreach(engine systick timer)
  if(engine STREQUAL "timer")
    set(suite test_stm32_pulse_timer)
    set(pulse_timer 1)
  else()
    set(suite test_stm32_timebase)
    set(pulse_timer 0)
  endif()
  add_executable(${suite} ${suite}.c stm32_host.c
    ${TRG_STM32_DIR}/pulse_${engine}.c ${TRG_STM32_DIR}/outputs.c)
  target_include_directories(${suite} PRIVATE ${TRG_STM32_DIR} ${CMOCKA_INCLUDE})
  target_compile_definitions(${suite} PRIVATE TRG_HOST_REGS TRG_PULSE_TIMER=${pulse_timer})
  target_link_libraries(${suite} PRIVATE trg_core ${CMOCKA_LIB})
  target_compile_options(${suite} PRIVATE ${TRG_WARNINGS})
  add_test(NAME ${suite} COMMAND ${suite})
endforeach()

# The STM32 I2C1 driver against a model of the peripheral (and the bridge on
# top), built for both bus speeds.
foreach(khz 100 400)
  set(suite test_stm32_i2c_${khz}k)
  add_executable(${suite} test_stm32_i2c.c stm32_i2c_model.c bridge_rig.c ${TRG_STM32_DIR}/i2c1.c)
  target_include_directories(${suite} PRIVATE ${TRG_STM32_DIR} ${CMOCKA_INCLUDE})
  target_compile_definitions(${suite} PRIVATE TRG_HOST_REGS TRG_HOST_I2C_MODEL
    TRG_PULSE_TIMER=0 TRG_I2C_KHZ=${khz}u)
  target_link_libraries(${suite} PRIVATE trg_posix_sim ${CMOCKA_LIB})
  target_compile_options(${suite} PRIVATE ${TRG_WARNINGS})
  add_test(NAME ${suite} COMMAND ${suite})
endforeach()

