/* libFuzzer target: arbitrary host bytes into the projector bridge (frame
 * parser, forwarding state machine, I2C layer) in front of the posix board's
 * simulated DLPC350 on a simulated bus; the first byte picks the bus faults
 * (absent controller, clock stretching, stuck SDA, not-ready status, data NAK,
 * bus error) and how the serial port trickles.
 * Invariants: no crash or sanitizer report; the frame parser never holds more
 * than one maximal frame; every byte the bridge sends forms valid bridge
 * frames of the four answer types; every transaction ends (the bridge goes
 * idle) within its bounded time; every well-formed frame is answered. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "brg/bridge.h"
#include "sim_dlpc350.h"
#include "sim_i2c.h"

static uint64_t now_us;
static const uint8_t *input;
static size_t input_len, input_pos;
static unsigned trickle; /* bytes the port delivers per poll (0: all) */
static struct brg_rx host;
static unsigned answers;

static uint64_t clock_now(void) { return now_us; }

static bool rx_pop(void *ctx, uint8_t *byte)
{
    (void)ctx;
    static unsigned given;
    if (input_pos >= input_len) return false;
    if (trickle && ++given > trickle) {
        given = 0;
        return false;
    }
    *byte = input[input_pos++];
    return true;
}

static size_t tx_free(void *ctx)
{
    (void)ctx;
    return (now_us / 7u) % 4u ? 64u : 0u; /* a host that sometimes stalls */
}

static void tx_write(void *ctx, const uint8_t *data, size_t len)
{
    (void)ctx;
    for (size_t i = 0; i < len; i++) {
        if (!brg_rx_push(&host, data[i])) abort();
        for (enum brg_rx_event ev; (ev = brg_rx_next(&host)) != BRG_RX_NONE;) {
            if (ev != BRG_RX_FRAME) abort(); /* the bridge sent a bad frame */
            answers++;
            if (host.type == BRG_TYPE_ERROR && (host.payload_len != 1u || host.payload[0] < 1u ||
                                                host.payload[0] > 7u))
                abort();
            if (host.type == BRG_TYPE_INFO && host.payload_len != BRG_INFO_LEN) abort();
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct sim_dlpc350 dlpc;
    static struct sim_i2c_bus bus;
    static struct brg_bridge bridge;
    static struct sim_dlpc350_image flash[SIM_DLPC350_FLASH_IMAGES];
    if (size < 1u) return 0;
    const uint8_t faults = data[0];
    input = data + 1;
    input_len = size - 1u;
    input_pos = 0;
    trickle = faults >> 6;
    now_us = 1000;
    answers = 0;
    (void)sim_dlpc350_parse_flash("0:8:3,1:1:24", flash);
    sim_dlpc350_init(&dlpc, flash);
    sim_i2c_init(&bus, &dlpc.target, (faults & 0x20u) ? 400u : 100u, clock_now);
    bus.fault.absent = (faults & 0x07u) == 1u;
    bus.fault.stretch_us = (faults & 0x07u) == 2u ? 3000u : 0u;
    if ((faults & 0x07u) == 3u) sim_i2c_stick_sda(&bus, (uint8_t)(1u + (faults >> 3 & 3u) * 4u));
    if ((faults & 0x07u) == 4u) sim_i2c_stick_sda(&bus, SIM_I2C_STUCK_FOREVER);
    if ((faults & 0x07u) == 5u) dlpc.busy_reads = 3u;
    if ((faults & 0x07u) == 6u) bus.fault.nak_data_at = 2u;
    bus.fault.bus_error = (faults & 0x07u) == 7u;
    const struct brg_i2c_master i2c = sim_i2c_master(&bus);
    const struct brg_serial serial = {NULL, rx_pop, tx_free, tx_write};
    brg_rx_init(&host, true);
    brg_bridge_init(&bridge, &serial, &i2c, &(struct brg_info){2, DLPC350_I2C_ADDRESS, 0});
    uint64_t busy_since = 0;
    while (input_pos < input_len || brg_bridge_busy(&bridge)) {
        brg_bridge_poll(&bridge, now_us);
        if (bridge.rx.len > BRG_MAX_FRAME) abort();
        if (bridge.phase == BRG_IDLE) busy_since = now_us;
        else if (now_us - busy_since > 400000u) abort(); /* a transaction that never ends */
        now_us += 50u;
    }
    /* Every frame and every rejected frame got exactly one answer. */
    if (bridge.count.frames + bridge.count.errors[BRG_ERR_CRC] + bridge.count.errors[BRG_ERR_LENGTH] +
            bridge.count.errors[BRG_ERR_TYPE] != answers)
        abort();
    return 0;
}
