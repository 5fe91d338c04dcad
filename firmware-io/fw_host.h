/*
 * fw_host.h - the bridge firmware (fw_bridge.h) built for the host: `tcrig bridge`. The host HAL
 * gives the firmware a clock (real, scaled or as fast as the bus takes it), a CAN controller
 * (an slcan adapter played on a tty or pseudo-terminal, or a SocketCAN interface), and a
 * DM-YB1820 link (the simulated instrument of drivers/sim in a simulated chamber that follows
 * the test program). The frames it puts out are real: the host's slcan and SocketCAN drivers,
 * candump and python-can read them.
 */
#ifndef FW_HOST_H
#define FW_HOST_H

#include "fw_bridge.h"

#include <stdio.h>

struct fw_host_opts {
	const char *config;  /* rig file (NULL: the default) */
	int sim;	     /* the simulated DM-YB1820 (the only link the host build has) */
	const char *speed;   /* "--speed": a number or "max"; NULL: real time */
	double final_C;	     /* NaN: the program's own */
	const char *slcan;   /* a tty to play an slcan adapter on */
	int pty;	     /* create a pseudo-terminal and link its other end at `slcan` */
	long baud;	     /* the tty's line speed */
	const char *can;     /* a SocketCAN interface */
	const char *log;     /* write every frame on the bus to this candump -l log */
	double drop;	     /* probability that a frame is lost on the wire (a fault to test) */
	double linger_s;     /* after the simulated test: wait this long for the host to close */
	int quiet;
};

void fw_host_opts_init(struct fw_host_opts *o);
/* Runs the bridge until its simulated test has ended and the host has closed the channel (or
 * linger_s passed), or until SIGINT/SIGTERM. 0, or a negative errno with tc_err_msg(). */
int fw_host_run(const struct fw_host_opts *o);

/* ---- inside the host build (fw_host_*.c) ------------------------------------------------- */

/* A CAN controller of the host build. */
struct fw_host_can {
	int fd;
	const char *name; /* the interface name a candump log gives the bus */
	void *priv;
	uint64_t (*now_us)(void *ctx); /* for slcan timestamps */
	void *now_ctx;
	int (*ready)(struct fw_host_can *c);
	int (*send)(struct fw_host_can *c, const struct fwbus_frame *f);
	int (*recv)(struct fw_host_can *c, struct fwbus_frame *f);
	void (*status)(struct fw_host_can *c, struct fw_can_status *st);
	short (*events)(struct fw_host_can *c); /* what to poll its fd for */
	void (*io)(struct fw_host_can *c, short revents);
	int (*closed_by_host)(struct fw_host_can *c); /* the host closed the channel after use */
	void (*close)(struct fw_host_can *c);
};

int fw_host_slcan_open(struct fw_host_can *c, const char *tty, int pty, long baud);
int fw_host_socketcan_open(struct fw_host_can *c, const char *iface);

/* The simulated DM-YB1820 link. */
struct tc_config;
struct fw_host_sim;
int fw_host_sim_open(struct fw_host_sim **s, struct tc_config *cfg, uint64_t (*now_us)(void *),
		     void *now_ctx);
void fw_host_sim_close(struct fw_host_sim *s);
extern const struct fw_link_ops fw_host_sim_ops;
/* When the next scan is due (HAL µs; UINT64_MAX: not started, or the test has ended). */
uint64_t fw_host_sim_next_us(const struct fw_host_sim *s);
int fw_host_sim_ended(const struct fw_host_sim *s);

#endif
