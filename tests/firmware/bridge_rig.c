#include "bridge_rig.h"

#include <setjmp.h>
#include <stdarg.h>
#include <string.h>

#include <cmocka.h>

struct rig rig;

static uint64_t clock_now(void) { return rig.now_us; }

static bool rx_pop(void *ctx, uint8_t *byte)
{
    (void)ctx;
    if (rig.in_pos >= rig.in_len) return false;
    *byte = rig.in[rig.in_pos++];
    return true;
}

static size_t tx_free(void *ctx)
{
    (void)ctx;
    const size_t room = sizeof rig.out - rig.out_len;
    return room < rig.tx_room ? room : rig.tx_room;
}

static void tx_write(void *ctx, const uint8_t *data, size_t len)
{
    (void)ctx;
    assert_true(len <= tx_free(NULL));
    memcpy(&rig.out[rig.out_len], data, len);
    rig.out_len += len;
}

void rig_reset(uint16_t khz)
{
    memset(&rig, 0, sizeof rig);
    rig.tx_room = SIZE_MAX;
    rig.now_us = 1000;
    struct sim_dlpc350_image flash[SIM_DLPC350_FLASH_IMAGES];
    assert_true(sim_dlpc350_parse_flash("0:8:3,1:1:24", flash));
    sim_dlpc350_init(&rig.dlpc, flash);
    sim_i2c_init(&rig.bus, &rig.dlpc.target, khz, clock_now);
    rig.i2c = sim_i2c_master(&rig.bus);
    rig.serial = (struct brg_serial){NULL, rx_pop, tx_free, tx_write};
    brg_bridge_init(&rig.bridge, &rig.serial, &rig.i2c,
                    &(struct brg_info){2, DLPC350_I2C_ADDRESS, 0x1234u});
    brg_rx_init(&rig.host, true);
}

void rig_use_master(const struct brg_i2c_master *master)
{
    brg_bridge_init(&rig.bridge, &rig.serial, master,
                    &(struct brg_info){2, DLPC350_I2C_ADDRESS, 0x1234u});
}

void rig_send_bytes(const uint8_t *bytes, size_t len)
{
    assert_true(rig.in_len + len <= sizeof rig.in);
    memcpy(&rig.in[rig.in_len], bytes, len);
    rig.in_len += len;
}

void rig_send_frame(uint8_t type, const uint8_t *payload, size_t len)
{
    uint8_t wire[BRG_MAX_FRAME];
    const size_t n = brg_frame_encode(wire, sizeof wire, type, payload, len);
    assert_int_not_equal(n, 0);
    rig_send_bytes(wire, n);
}

struct answer rig_answer(uint64_t max_us)
{
    const uint64_t t0 = rig.now_us;
    for (;;) {
        while (rig.out_read < rig.out_len) {
            assert_true(brg_rx_push(&rig.host, rig.out[rig.out_read++]));
            const enum brg_rx_event ev = brg_rx_next(&rig.host);
            if (ev == BRG_RX_NONE) continue;
            assert_int_equal(ev, BRG_RX_FRAME); /* the bridge sends only good frames */
            struct answer a = {.type = rig.host.type, .len = rig.host.payload_len,
                               .took_us = rig.now_us - t0};
            memcpy(a.payload, rig.host.payload, a.len);
            return a;
        }
        if (rig.now_us - t0 > max_us) fail_msg("no answer within %llu us", (unsigned long long)max_us);
        brg_bridge_poll(&rig.bridge, rig.now_us);
        if (rig.tick) rig.tick();
        rig.now_us += 10u;
    }
}

struct answer rig_command(uint16_t cmd, const uint8_t *data, size_t len, bool read)
{
    uint8_t packet[BRG_MAX_PAYLOAD];
    assert_true(len + DLPC350_COMMAND_HEADER <= sizeof packet);
    rig.seq = (uint8_t)(rig.seq % 255u + 1u);
    packet[0] = (uint8_t)((read ? DLPC350_FLAG_READ : 0u) | DLPC350_FLAG_REPLY);
    packet[1] = rig.seq;
    packet[2] = (uint8_t)(len + 2u);
    packet[3] = (uint8_t)((len + 2u) >> 8);
    packet[4] = (uint8_t)cmd;
    packet[5] = (uint8_t)(cmd >> 8);
    if (len) memcpy(&packet[6], data, len);
    rig_send_frame(BRG_TYPE_COMMAND, packet, len + DLPC350_COMMAND_HEADER);
    return rig_answer(1000000u);
}

void rig_assert_ack(const struct answer *a)
{
    assert_int_equal(a->type, BRG_TYPE_REPLY);
    assert_true(a->len >= DLPC350_REPLY_HEADER);
    assert_int_equal(a->payload[1], rig.seq);
    if (a->payload[0] & DLPC350_FLAG_NACK)
        fail_msg("NACK: %s", sim_dlpc350_refusal(&rig.dlpc, 0) ? sim_dlpc350_refusal(&rig.dlpc, 0) : "?");
}

uint8_t rig_read_byte(uint16_t cmd)
{
    const struct answer a = rig_command(cmd, NULL, 0, true);
    rig_assert_ack(&a);
    assert_int_equal(a.len, DLPC350_REPLY_HEADER + 1u);
    return a.payload[4];
}
