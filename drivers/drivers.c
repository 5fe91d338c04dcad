/*
 * drivers.c - the registry of gauge sources, chamber controllers and truth models. Each driver
 * exports one statically initialised table of operations; this file lists them once.
 */
#include "drivers.h"

#include <string.h>

extern const struct tc_source_ops tc_source_sim;
extern const struct tc_source_ops tc_source_slcan;
extern const struct tc_source_ops tc_source_socketcan;
extern const struct tc_source_ops tc_source_candump; /* replay/replay_candump_src.c */
extern const struct tc_source_ops tc_source_session; /* replay/replay_session_src.c */
extern const struct tc_chamber_ops tc_chamber_sim;
extern const struct tc_chamber_ops tc_chamber_modbus;
extern const struct tc_truth_ops tc_truth_simple;
extern const struct tc_truth_ops tc_truth_twin;	/* twin/twin_truth.c */

static const struct tc_source_ops *const sources[] = {
	&tc_source_sim,
	&tc_source_slcan,
	&tc_source_socketcan,
	&tc_source_candump,
	&tc_source_session,
};

static const struct tc_chamber_ops *const chambers[] = {
	&tc_chamber_sim,
	&tc_chamber_modbus,
};

static const struct tc_truth_ops *const truths[] = {
	&tc_truth_simple,
	&tc_truth_twin,
};

const struct tc_source_ops *tc_source_find(const char *name)
{
	for (size_t i = 0; i < TC_ARRAY_SIZE(sources); i++)
		if (strcmp(sources[i]->name, name) == 0)
			return sources[i];
	tc_err(-ENOENT, "no gauge source \"%s\" in this build", name);
	return NULL;
}

int tc_source_open(struct tc_source *src, const char *name, const struct tc_config *cfg)
{
	const struct tc_source_ops *ops = tc_source_find(name);
	int rc;

	if (!ops)
		return -ENOENT;

	src->ops = ops;
	src->priv = NULL;
	memset(&src->stats, 0, sizeof(src->stats));
	rc = ops->open(src, cfg);
	if (rc < 0)
		src->ops = NULL; /* open cleans up after itself */
	return rc;
}

void tc_source_close(struct tc_source *src)
{
	if (src->ops && src->ops->close)
		src->ops->close(src);
	src->ops = NULL;
	src->priv = NULL;
}

const struct tc_chamber_ops *tc_chamber_find(const char *name)
{
	for (size_t i = 0; i < TC_ARRAY_SIZE(chambers); i++)
		if (strcmp(chambers[i]->name, name) == 0)
			return chambers[i];
	tc_err(-ENOENT, "no chamber driver \"%s\" in this build", name);
	return NULL;
}

int tc_chamber_open(struct tc_chamber *ch, const char *name, const struct tc_config *cfg)
{
	const struct tc_chamber_ops *ops = tc_chamber_find(name);
	int rc;

	if (!ops)
		return -ENOENT;

	ch->ops = ops;
	ch->priv = NULL;
	rc = ops->open(ch, cfg);
	if (rc < 0)
		ch->ops = NULL; /* open cleans up after itself */
	return rc;
}

void tc_chamber_close(struct tc_chamber *ch)
{
	if (ch->ops && ch->ops->close)
		ch->ops->close(ch);
	ch->ops = NULL;
	ch->priv = NULL;
}

const struct tc_truth_ops *tc_truth_find(const char *name)
{
	for (size_t i = 0; i < TC_ARRAY_SIZE(truths); i++)
		if (strcmp(truths[i]->name, name) == 0)
			return truths[i];
	/* a twin-style configuration file: the twin with that file */
	if (tc_truth_is_twin_file(name))
		return &tc_truth_twin;
	tc_err(-ENOENT, "no truth model \"%s\" in this build", name);
	return NULL;
}
