/* The projector link: the bridge's serial framing (daemon/packscan/devices/
 * PROJECTOR_LINK.md).
 *
 *   A5 5A | type u8 | length u16 LE (0..512) | payload | CRC-16 u16 LE
 *
 * CRC-16/CCITT-FALSE (trg/crc16.h) over type, length and payload.  The parser
 * takes one byte at a time and holds at most one maximal frame; on a wrong
 * type, an out-of-range length or a CRC mismatch it reports the fault, drops
 * one byte after the bad sync and scans again, so a corrupted frame never hides
 * the next good one (the same rule as the daemon's decoder). */
#ifndef BRG_LINK_H
#define BRG_LINK_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define BRG_LINK_VERSION 1u
#define BRG_SYNC_0 0xA5u
#define BRG_SYNC_1 0x5Au
#define BRG_HEADER 5u /* sync (2) + type (1) + length (2) */
#define BRG_MAX_PAYLOAD 512u
#define BRG_MAX_FRAME (BRG_HEADER + BRG_MAX_PAYLOAD + 2u)

enum brg_frame_type {
    BRG_TYPE_COMMAND = 0x01,   /* host -> bridge: one DLPC350 command packet */
    BRG_TYPE_HELLO = 0x02,     /* host -> bridge: empty, asks for INFO */
    BRG_TYPE_FORWARDED = 0x80, /* bridge -> host: delivered, no reply wanted */
    BRG_TYPE_REPLY = 0x81,     /* bridge -> host: the controller's reply packet */
    BRG_TYPE_INFO = 0x82,      /* bridge -> host: versions and bus (BRG_INFO_LEN) */
    BRG_TYPE_ERROR = 0x8F,     /* bridge -> host: one byte, enum brg_error */
};

enum brg_error {
    BRG_ERR_CRC = 1,         /* frame CRC mismatch */
    BRG_ERR_LENGTH = 2,      /* frame length out of range */
    BRG_ERR_TYPE = 3,        /* unknown frame type */
    BRG_ERR_NO_ANSWER = 4,   /* controller did not answer (address NAK, never ready) */
    BRG_ERR_BUS = 5,         /* I2C bus error: data NAK, timeout, stuck or lost bus */
    BRG_ERR_PACKET = 6,      /* malformed controller packet */
    BRG_ERR_UNSUPPORTED = 7, /* the bridge has no I2C form of this command */
};

/* INFO payload: link version, firmware major/minor/patch, board (trg_board_id),
 * I2C 7-bit address, bus speed kHz u16, build id u32. */
#define BRG_INFO_LEN 12u

enum brg_rx_event {
    BRG_RX_NONE = 0,   /* need more bytes */
    BRG_RX_FRAME,      /* rx->type, rx->payload, rx->payload_len are valid until the next call */
    BRG_RX_BAD_TYPE,
    BRG_RX_BAD_LENGTH,
    BRG_RX_BAD_CRC,
};

struct brg_rx {
    uint8_t buf[BRG_MAX_FRAME];
    uint16_t start, len; /* unconsumed bytes: buf[start .. start + len) */
    uint16_t consumed;   /* the frame last returned, dropped at the next call */
    bool host_side;      /* accepts bridge -> host types (else host -> bridge) */
    uint32_t skipped;    /* bytes passed over while looking for a sync */
    uint8_t type;
    uint8_t *payload; /* inside buf: the bridge rewrites a command in place */
    uint16_t payload_len;
};

/* host_side false: the bridge's parser (COMMAND, HELLO); true: the host's. */
void brg_rx_init(struct brg_rx *rx, bool host_side);
/* Forgets buffered bytes (a partial frame the host abandoned); keeps counters. */
void brg_rx_clear(struct brg_rx *rx);
/* Appends one byte; false (byte not taken) only if brg_rx_next was not called
 * since the buffer filled, which a caller alternating push and next never sees. */
bool brg_rx_push(struct brg_rx *rx, uint8_t byte);
/* The next event in the bytes pushed so far. */
enum brg_rx_event brg_rx_next(struct brg_rx *rx);

/* Writes one frame into out (cap bytes); returns its length, or 0 when
 * len > BRG_MAX_PAYLOAD or the frame does not fit. */
size_t brg_frame_encode(uint8_t *out, size_t cap, uint8_t type, const uint8_t *payload,
                        size_t len);

#endif
