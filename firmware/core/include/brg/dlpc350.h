/* The DLPC350 commands the bridge forwards: the USB command code the daemon
 * sends, the controller's I2C sub-address and the data lengths.
 *
 * I2C form (TI DLPC350 programmer's guide, DLPU010; see PROJECTOR_LINK.md for
 * what was checked where):
 *   write:  S | addr+W | sub | 0x80 | data ... | P
 *   read:   S | addr+W | 0x15 | sub | P,  then  S | addr+R | status | data ... | P
 *   status: S | addr+R | status | P  (after a write, when a reply is wanted)
 * The status byte is the controller's answer to the previous command: bit 0
 * done, bit 1 error (refused); bit 0 clear means "not ready, read again".
 * Multi-byte values are little-endian, as over USB (firmware 3.0 and later). */
#ifndef BRG_DLPC350_H
#define BRG_DLPC350_H
#include <stdint.h>

#define DLPC350_I2C_ADDRESS 0x1Au   /* 7-bit; 0x1B with the address pin strapped high */
#define DLPC350_I2C_READ_REQUEST 0x15u
#define DLPC350_I2C_WRITE 0x80u      /* sub-address bit 7: a write */
#define DLPC350_STATUS_DONE 0x01u
#define DLPC350_STATUS_ERROR 0x02u

/* USB packet: [flags][seq][len lo][len hi][cmd lo][cmd hi][data ...] */
#define DLPC350_FLAG_READ 0x80u
#define DLPC350_FLAG_REPLY 0x40u
#define DLPC350_FLAG_NACK 0x20u
#define DLPC350_FLAG_DEST 0x07u
#define DLPC350_COMMAND_HEADER 6u
#define DLPC350_REPLY_HEADER 4u
#define DLPC350_MAX_READ 16u /* longest fixed read: 0x0205 version */

#define DLPC350_NO_WRITE 0xFFFFu /* write_len: read-only */
#define DLPC350_VARIABLE 0xFFFEu /* write_len: any length (mailbox data) */

struct dlpc350_command {
    uint16_t usb;       /* USB command code, e.g. 0x1A1B */
    uint8_t i2c;        /* I2C read sub-address; the write form has bit 7 set */
    uint8_t read_len;   /* data bytes a read returns; 0: not readable over I2C */
    uint16_t write_len; /* data bytes a write takes, or DLPC350_NO_WRITE / _VARIABLE */
    const char *name;
};

/* The entry for a USB command code, or NULL. */
const struct dlpc350_command *dlpc350_by_usb(uint16_t usb);
/* The entry for an I2C read sub-address (bit 7 clear), or NULL. */
const struct dlpc350_command *dlpc350_by_i2c(uint8_t sub);

#endif
