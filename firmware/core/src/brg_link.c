/* Projector-link framing (see brg/link.h). */
#include "brg/link.h"

#include <string.h>

#include "trg/crc16.h"

void brg_rx_init(struct brg_rx *rx, bool host_side)
{
    memset(rx, 0, sizeof *rx);
    rx->host_side = host_side;
}

void brg_rx_clear(struct brg_rx *rx)
{
    rx->start = 0;
    rx->len = 0;
    rx->consumed = 0;
}

static void drop(struct brg_rx *rx, uint16_t n)
{
    rx->start = (uint16_t)(rx->start + n);
    rx->len = (uint16_t)(rx->len - n);
    if (rx->len == 0u) rx->start = 0;
}

bool brg_rx_push(struct brg_rx *rx, uint8_t byte)
{
    if (rx->consumed) {
        drop(rx, rx->consumed);
        rx->consumed = 0;
    }
    if (rx->len >= sizeof rx->buf) return false;
    if (rx->start + rx->len >= sizeof rx->buf) {
        memmove(rx->buf, &rx->buf[rx->start], rx->len);
        rx->start = 0;
    }
    rx->buf[rx->start + rx->len] = byte;
    rx->len++;
    return true;
}

static bool type_allowed(const struct brg_rx *rx, uint8_t type)
{
    if (rx->host_side)
        return type == BRG_TYPE_FORWARDED || type == BRG_TYPE_REPLY || type == BRG_TYPE_INFO ||
               type == BRG_TYPE_ERROR;
    return type == BRG_TYPE_COMMAND || type == BRG_TYPE_HELLO;
}

enum brg_rx_event brg_rx_next(struct brg_rx *rx)
{
    if (rx->consumed) {
        drop(rx, rx->consumed);
        rx->consumed = 0;
    }
    while (rx->len) {
        const uint8_t *b = &rx->buf[rx->start];
        if (b[0] != BRG_SYNC_0 || (rx->len >= 2u && b[1] != BRG_SYNC_1)) {
            rx->skipped++;
            drop(rx, 1);
            continue;
        }
        if (rx->len < BRG_HEADER) return BRG_RX_NONE;
        const uint16_t length = (uint16_t)(b[3] | (uint16_t)b[4] << 8);
        if (!type_allowed(rx, b[2])) {
            drop(rx, 1);
            return BRG_RX_BAD_TYPE;
        }
        if (length > BRG_MAX_PAYLOAD) {
            drop(rx, 1);
            return BRG_RX_BAD_LENGTH;
        }
        const uint16_t total = (uint16_t)(BRG_HEADER + length + 2u);
        if (rx->len < total) return BRG_RX_NONE;
        const uint16_t got = (uint16_t)(b[BRG_HEADER + length] |
                                        (uint16_t)b[BRG_HEADER + length + 1u] << 8);
        if (got != trg_crc16(&b[2], 3u + (size_t)length)) {
            drop(rx, 1);
            return BRG_RX_BAD_CRC;
        }
        rx->type = b[2];
        rx->payload = &rx->buf[rx->start + BRG_HEADER];
        rx->payload_len = length;
        rx->consumed = total;
        return BRG_RX_FRAME;
    }
    return BRG_RX_NONE;
}

size_t brg_frame_encode(uint8_t *out, size_t cap, uint8_t type, const uint8_t *payload,
                        size_t len)
{
    if (len > BRG_MAX_PAYLOAD || cap < BRG_HEADER + len + 2u) return 0;
    out[0] = BRG_SYNC_0;
    out[1] = BRG_SYNC_1;
    out[2] = type;
    out[3] = (uint8_t)len;
    out[4] = (uint8_t)(len >> 8);
    if (len) memmove(&out[BRG_HEADER], payload, len);
    const uint16_t crc = trg_crc16(&out[2], 3u + len);
    out[BRG_HEADER + len] = (uint8_t)crc;
    out[BRG_HEADER + len + 1u] = (uint8_t)(crc >> 8);
    return BRG_HEADER + len + 2u;
}
