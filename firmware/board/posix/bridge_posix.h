/* The posix board's projector bridge: the portable bridge core on a second
 * pty, forwarding to a simulated DLPC350 (sim_dlpc350.c) over a simulated I2C
 * bus (sim_i2c.c).  Tests drive the simulation through control lines on the
 * program's stdin, one reply line each on stdout:
 *
 *   state                 state display=D source=S trigger=T action=A exposure=E
 *                         period=P lut=HEX8 validation=0xVV hw=0xHH written=N
 *                         images=M refusals=R ignored=I
 *   lut                   lut W0 W1 ... (the entries the LUT config names, hex)
 *   refusals              refusals TEXT|TEXT|... (most recent first, at most 8)
 *   trigger               shown INDEX IMAGE NUMBER DEPTH INVERT, or shown none
 *   power-cycle           ok (every controller setting lost, flash kept)
 *   fault NAME VALUE      ok: absent 0/1, stretch-us N, stuck-sda CLOCKS (255 for
 *                         ever), nak-data N (one-shot), busy N (status reads),
 *                         bus-error 1 (one-shot)
 *   counters              counters frames=.. commands=.. replies=.. nacks=..
 *                         errors=E1,..,E7 timeouts=.. recoveries=.. failed=..
 *                         address_retries=.. status_retries=.. scl_pulses=..
 * Anything else answers "error ...". */
#ifndef BRIDGE_POSIX_H
#define BRIDGE_POSIX_H
#include <stdbool.h>
#include <stdint.h>

struct posix_bridge_options {
    const char *link_path;  /* symlink to the bridge pty, or NULL */
    const char *flash_spec; /* "IDX:DEPTH:SLOTS,..." */
    uint16_t khz;           /* simulated bus speed */
};

/* Opens the pty (its path printed on stdout) and starts the bridge. */
bool posix_bridge_start(const struct posix_bridge_options *options);
bool posix_bridge_enabled(void);
int posix_bridge_fd(void);
bool posix_bridge_output_pending(void);
/* Reads what the host sent, runs the bridge, writes its answers. */
void posix_bridge_service(void);
/* How long the main loop may sleep (µs) without delaying the bridge. */
uint32_t posix_bridge_max_wait_us(void);
/* The trigger board's projector output pulsed: TRIG_IN_1 of the controller. */
void posix_bridge_projector_pulse(void);
/* One control line (without its newline); prints one reply line. */
void posix_bridge_control(const char *line);
void posix_bridge_stop(const char *link_path);

#endif
