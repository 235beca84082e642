# Firmware rules (included from the top-level Makefile). Owned by firmware/.
#   firmware-test   host unit tests (cmocka, ASan/UBSan, ctest), STM32 ELF with
#                   size limits, short fuzz of the trigger frame parser and of
#                   the projector bridge
#   firmware-posix  the core as a host program on a pty (used by the daemon)
#   firmware-elf    STM32F405/407 images, arm-none-eabi-size, limits checked:
#                   build/stm32f4/ shipped (PACKSCAN_PULSE_ENGINE=timer),
#                   build/stm32f4-qemu/ for QEMU (PACKSCAN_PULSE_ENGINE=systick)
#   firmware-fuzz   minutes-long fuzz run (FW_FUZZ_LONG_SECONDS)
FW_DIR := $(ROOT)/firmware
FW_BUILD := $(FW_DIR)/build
FW_FLASH_LIMIT := 32768
FW_RAM_LIMIT := 8192
FW_FUZZ_SECONDS ?= 15
FW_BRIDGE_FUZZ_SECONDS ?= 10
FW_FUZZ_LONG_SECONDS ?= 300
FW_ELF := $(FW_BUILD)/stm32f4/board/stm32f4/packscan-trigger.elf
FW_QEMU_ELF := $(FW_BUILD)/stm32f4-qemu/board/stm32f4/packscan-trigger.elf
FW_CMAKE := cmake -G Ninja -S $(FW_DIR) -Wno-dev --log-level=WARNING

.PHONY: firmware-test firmware-unit firmware-posix firmware-elf firmware-fuzz \
	firmware-fuzz-short firmware-fuzz-build

firmware-test: firmware-unit firmware-elf firmware-fuzz-short

firmware-unit:
	@$(FW_CMAKE) -B $(FW_BUILD)/host -DCMAKE_C_COMPILER=gcc -DCMAKE_BUILD_TYPE=Debug \
	  -DTRG_SANITIZE=ON >/dev/null
	@ninja -C $(FW_BUILD)/host --quiet
	@cd $(FW_BUILD)/host && ctest --output-on-failure
	@cd $(FW_BUILD)/host/tests && for t in test_*; do [ -x "$$t" ] && ./$$t 2>&1; done | \
	  awk '/\[  PASSED  \]/ {p += $$4} /\[  FAILED  \]/ && /test\(s\)\./ {f += $$4} \
	  END {printf "firmware: %d cmocka tests passed, %d failed (ASan/UBSan)\n", p, f}'

firmware-posix:
	@$(FW_CMAKE) -B $(FW_BUILD)/posix -DCMAKE_BUILD_TYPE=Release -DTRG_TESTS=OFF >/dev/null
	@ninja -C $(FW_BUILD)/posix --quiet packscan-trigger-posix

# Two images from one source: the shipped one (TIM2 output-compare pulse engine) and
# the one QEMU runs (SysTick + BSRR pulse engine; QEMU 7.2 has no usable TIM2).
firmware-elf:
	@for variant in "stm32f4 timer" "stm32f4-qemu systick"; do set -- $$variant; \
	  $(FW_CMAKE) -B $(FW_BUILD)/$$1 -DCMAKE_TOOLCHAIN_FILE=$(FW_DIR)/cmake/arm-none-eabi.cmake \
	    -DCMAKE_BUILD_TYPE=Release -DTRG_TESTS=OFF -DPACKSCAN_PULSE_ENGINE=$$2 >/dev/null && \
	  ninja -C $(FW_BUILD)/$$1 --quiet >/dev/null || exit 1; done
	@for variant in "$(FW_ELF) timer" "$(FW_QEMU_ELF) systick"; do set -- $$variant; \
	  echo "firmware: $$2 pulse engine: $${1#$(ROOT)/}"; arm-none-eabi-size $$1 || exit 1; \
	  arm-none-eabi-size -A $$1 | awk -v fl=$(FW_FLASH_LIMIT) -v rl=$(FW_RAM_LIMIT) -v eng=$$2 \
	  '$$3 >= 134217728 && $$3 < 135266304 { flash += $$2 } \
	   $$3 >= 536870912 && $$3 < 537001984 { ram += $$2 } $$1 == ".data" { flash += $$2 } \
	   END { printf "firmware: %s: flash %d / %d bytes, RAM %d / %d bytes (stack included)\n", eng, flash, fl, ram, rl; \
	    if (flash > fl || ram > rl) { print "firmware: over the size limit"; exit 1 } }' || exit 1; done

firmware-fuzz-build:
	@$(FW_CMAKE) -B $(FW_BUILD)/fuzz -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DTRG_FUZZ=ON -DTRG_TESTS=OFF >/dev/null
	@ninja -C $(FW_BUILD)/fuzz --quiet fuzz_frame_parser fuzz_projector_link
	@mkdir -p $(FW_BUILD)/fuzz/corpus $(FW_BUILD)/fuzz/corpus_bridge
	@$(PY) -c 'import json, sys, pathlib; d = json.load(open(sys.argv[1])); out = pathlib.Path(sys.argv[2]); \
	  [(out / v["name"]).write_bytes(bytes.fromhex(v["wire_hex"])) for v in d["vectors"] + d["malformed"]]' \
	  $(ROOT)/tests/vectors/trigger_frames.json $(FW_BUILD)/fuzz/corpus
	@# bridge seeds: the first byte picks the bus faults (fuzz_projector_link.c), then frames
	@$(PY) -c 'import json, sys, pathlib; d = json.load(open(sys.argv[1])); out = pathlib.Path(sys.argv[2]); \
	  [(out / (v["name"] + "_" + str(f))).write_bytes(bytes([f]) + bytes.fromhex(v["wire_hex"])) \
	   for v in d["vectors"] + d["malformed"] if v.get("type", 1) in (1, 2) for f in range(8)]' \
	  $(ROOT)/tests/vectors/projector_frames.json $(FW_BUILD)/fuzz/corpus_bridge

# One libFuzzer run: $(1) target, $(2) corpus, $(3) seconds, $(4) max input length.
define fw_fuzz_run
cd $(FW_BUILD)/fuzz && ./$(1) -max_total_time=$(3) -max_len=$(4) -print_final_stats=1 $(2) 2>&1 | \
  grep -E "^(stat::number_of_executed_units|Done|==)|ERROR|SUMMARY" ; \
  test $${PIPESTATUS[0]} -eq 0 && echo "firmware: $(1) fuzz $(3) s, no crash"
endef

firmware-fuzz-short: firmware-fuzz-build
	@$(call fw_fuzz_run,fuzz_frame_parser,corpus,$(FW_FUZZ_SECONDS),512)
	@$(call fw_fuzz_run,fuzz_projector_link,corpus_bridge,$(FW_BRIDGE_FUZZ_SECONDS),2048)

firmware-fuzz: firmware-fuzz-build
	@$(call fw_fuzz_run,fuzz_frame_parser,corpus,$(FW_FUZZ_LONG_SECONDS),512)
	@$(call fw_fuzz_run,fuzz_projector_link,corpus_bridge,$(FW_FUZZ_LONG_SECONDS),2048)
