/* The DLPC350 command table (see brg/dlpc350.h).  USB codes and lengths as in
 * daemon/packscan/devices/dlpc350.py; I2C sub-addresses from TI's DLPC350 API
 * (dlpc350_api.cpp: "(I2C: 0x..)" for each command) and the programmer's guide. */
#include "brg/dlpc350.h"

#include <stddef.h>

static const struct dlpc350_command commands[] = {
    {0x0205u, 0x11u, 16u, DLPC350_NO_WRITE, "version"},
    {0x1A0Au, 0x20u, 1u, DLPC350_NO_WRITE, "hardware status"},
    {0x1A0Bu, 0x21u, 1u, DLPC350_NO_WRITE, "system status"},
    {0x1A0Cu, 0x22u, 1u, DLPC350_NO_WRITE, "main status"},
    {0x1A24u, 0x65u, 1u, 1u, "pattern start/stop"},
    {0x1A29u, 0x66u, 8u, 8u, "exposure/period"},
    {0x1A1Bu, 0x69u, 1u, 1u, "display mode"},
    {0x1A22u, 0x6Fu, 1u, 1u, "pattern source"},
    {0x1A23u, 0x70u, 1u, 1u, "trigger mode"},
    {0x1A31u, 0x75u, 4u, 4u, "LUT config"},
    {0x1A32u, 0x76u, 1u, 1u, "mailbox address"},
    {0x1A33u, 0x77u, 1u, 1u, "mailbox control"},
    {0x1A34u, 0x78u, 0u, DLPC350_VARIABLE, "mailbox data"},
    {0x1A1Au, 0x7Du, 1u, 1u, "validate"},
};
#define N_COMMANDS (sizeof commands / sizeof commands[0])

const struct dlpc350_command *dlpc350_by_usb(uint16_t usb)
{
    for (size_t i = 0; i < N_COMMANDS; i++)
        if (commands[i].usb == usb) return &commands[i];
    return NULL;
}

const struct dlpc350_command *dlpc350_by_i2c(uint8_t sub)
{
    for (size_t i = 0; i < N_COMMANDS; i++)
        if (commands[i].i2c == sub) return &commands[i];
    return NULL;
}
