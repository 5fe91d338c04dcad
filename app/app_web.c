/*
 * app_web.c - the monitor's own files, built into the executable (app/web/: the page, its script
 * and style, the plotting code the report shares), and Debian's dygraphs (libjs-dygraphs), read
 * once from /usr/share/javascript/dygraphs. The monitor serves these and nothing else: a request
 * is looked up by name in this table, never mapped onto the file system.
 */
#include "app_watch.h"

#include <stdlib.h>
#include <string.h>

/* Embeds a file as sym[] .. sym_end[] (GNU as .incbin; the path is from the source tree's top,
 * where make runs the compiler; the Makefile makes this object depend on app/web/). */
#define TC_INCBIN(sym, file)                                                                      \
	__asm__(".section .rodata\n.global " #sym "\n.balign 16\n" #sym ":\n.incbin \"" file     \
		"\"\n.global " #sym "_end\n" #sym "_end:\n.byte 0\n.previous\n");                 \
	extern const char sym[], sym##_end[]

TC_INCBIN(tc_web_monitor_html, "app/web/monitor.html");
TC_INCBIN(tc_web_monitor_js, "app/web/monitor.js");
TC_INCBIN(tc_web_plots_js, "app/web/plots.js");
TC_INCBIN(tc_web_style_css, "app/web/style.css");

#define DYGRAPHS_DIR "/usr/share/javascript/dygraphs/"

static struct tc_web_file files[] = {
	{"monitor.html", "text/html; charset=utf-8", NULL, 0},
	{"monitor.js", "text/javascript; charset=utf-8", NULL, 0},
	{"plots.js", "text/javascript; charset=utf-8", NULL, 0},
	{"style.css", "text/css; charset=utf-8", NULL, 0},
	{"dygraph.min.js", "text/javascript; charset=utf-8", NULL, 0},
	{"dygraph.min.css", "text/css; charset=utf-8", NULL, 0},
};

static pthread_mutex_t load_mu = PTHREAD_MUTEX_INITIALIZER;
static char *dygraph_js, *dygraph_css;

static void set_embedded(void)
{
	const char *start[] = {tc_web_monitor_html, tc_web_monitor_js, tc_web_plots_js,
			       tc_web_style_css};
	const char *end[] = {tc_web_monitor_html_end, tc_web_monitor_js_end, tc_web_plots_js_end,
			     tc_web_style_css_end};

	for (int i = 0; i < 4; i++) {
		files[i].data = start[i];
		files[i].len = (size_t)(end[i] - start[i]);
	}
}

static int slurp(const char *path, char **out, size_t *len)
{
	FILE *f = fopen(path, "rb");
	char *buf;
	long n;

	if (!f)
		return tc_err(-ENOENT, "%s: cannot read (%s); the monitor and the report need "
				       "Debian's libjs-dygraphs (scripts/install-deps installs it)",
			      path, strerror(errno));
	if (fseek(f, 0, SEEK_END) < 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) < 0) {
		fclose(f);
		return tc_err(-EIO, "%s: cannot read", path);
	}
	buf = malloc((size_t)n + 1);
	if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) {
		free(buf);
		fclose(f);
		return tc_err(-EIO, "%s: cannot read", path);
	}
	buf[n] = '\0';
	fclose(f);
	*out = buf;
	*len = (size_t)n;
	return 0;
}

static void free_dygraphs(void)
{
	free(dygraph_js);
	free(dygraph_css);
}

int tc_web_load_dygraphs(void)
{
	int rc = 0;

	pthread_mutex_lock(&load_mu);
	set_embedded();
	if (!dygraph_js) {
		size_t a = 0, b = 0;
		rc = slurp(DYGRAPHS_DIR "dygraph.min.js", &dygraph_js, &a);
		if (rc >= 0)
			rc = slurp(DYGRAPHS_DIR "dygraph.min.css", &dygraph_css, &b);
		if (rc >= 0) {
			files[4].data = dygraph_js;
			files[4].len = a;
			files[5].data = dygraph_css;
			files[5].len = b;
			atexit(free_dygraphs);
		} else {
			free(dygraph_js);
			free(dygraph_css);
			dygraph_js = dygraph_css = NULL;
		}
	}
	pthread_mutex_unlock(&load_mu);
	return rc;
}

const struct tc_web_file *tc_web_file(const char *name)
{
	for (size_t i = 0; i < TC_ARRAY_SIZE(files); i++)
		if (files[i].data && strcmp(files[i].name, name) == 0)
			return &files[i];
	return NULL;
}

void tc_web_inline(FILE *out, const char *tag, const char *name)
{
	const struct tc_web_file *wf = tc_web_file(name);

	fprintf(out, "<%s>", tag);
	if (wf)
		fwrite(wf->data, 1, wf->len, out);
	fprintf(out, "</%s>\n", tag);
}
