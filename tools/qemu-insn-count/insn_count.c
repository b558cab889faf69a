/*
 * QEMU TCG plugin: count guest instructions executed between marker addresses.
 *
 *   qemu-system-arm ... -plugin ./libinsn_count.so,b0=0xADDR,e0=0xADDR[,b1=..,e1=..],out=FILE
 *
 * For each pair k, every execution of the instruction at b<k> opens a window and the next
 * execution of the instruction at e<k> closes it; the instructions executed in between (the one
 * at b<k> included, the one at e<k> excluded) are one sample. Written to FILE (or stderr) as
 * "pair <k> samples <n> min <a> max <b> total <t>" lines, then one "sample <k> <count>" line per
 * window. Single vCPU (Cortex-M) only. Thumb addresses: pass the symbol address with bit 0 clear.
 * Optional hist=FILE: per-address execution counts (whole run, addresses below 1 MiB) for
 * profiling, as "0xADDR count" lines.
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qemu-plugin-min.h"

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

#define MAX_PAIRS 4
#define MAX_SAMPLES 65536

static uint64_t insn_count; /* every executed instruction, inline-incremented */
static uint64_t begin_addr[MAX_PAIRS], end_addr[MAX_PAIRS];
static int n_pairs;
static uint64_t opened_at[MAX_PAIRS];
static int open_flag[MAX_PAIRS];
static uint64_t n_samples[MAX_PAIRS], min_s[MAX_PAIRS], max_s[MAX_PAIRS], total_s[MAX_PAIRS];
static uint32_t *samples[MAX_PAIRS];
static char out_path[1024];
static char hist_path[1024];
#define HIST_SLOTS (1u << 19) /* 1 MiB of Thumb code, 2-byte granules */
static uint64_t *hist;

static void on_begin(unsigned int vcpu, void *ud)
{
    int k = (int)(intptr_t)ud;
    (void)vcpu;
    /* Whether this insn's own inline add ran before or after this callback, the begin and end
       callbacks see the counter the same way, so the difference is exact. */
    opened_at[k] = insn_count;
    open_flag[k] = 1;
}

static void on_end(unsigned int vcpu, void *ud)
{
    int k = (int)(intptr_t)ud;
    (void)vcpu;
    if (!open_flag[k]) {
        return;
    }
    uint64_t d = insn_count - opened_at[k];
    open_flag[k] = 0;
    if (n_samples[k] < MAX_SAMPLES) {
        samples[k][n_samples[k]] = (uint32_t)d;
    }
    if (n_samples[k] == 0 || d < min_s[k]) min_s[k] = d;
    if (d > max_s[k]) max_s[k] = d;
    total_s[k] += d;
    n_samples[k]++;
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &insn_count, 1);
        if (hist && pc / 2 < HIST_SLOTS) {
            qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &hist[pc / 2], 1);
        }
        for (int k = 0; k < n_pairs; k++) {
            if (pc == begin_addr[k]) {
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_begin, QEMU_PLUGIN_CB_NO_REGS,
                                                       (void *)(intptr_t)k);
            }
            if (pc == end_addr[k]) {
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, QEMU_PLUGIN_CB_NO_REGS,
                                                       (void *)(intptr_t)k);
            }
        }
    }
}

static void at_plugin_exit(qemu_plugin_id_t id, void *ud)
{
    (void)id;
    (void)ud;
    FILE *f = out_path[0] ? fopen(out_path, "w") : NULL;
    FILE *o = f ? f : stderr;
    fprintf(o, "total_insns %" PRIu64 "\n", insn_count);
    for (int k = 0; k < n_pairs; k++) {
        fprintf(o, "pair %d samples %" PRIu64 " min %" PRIu64 " max %" PRIu64 " total %" PRIu64 "\n", k,
                n_samples[k], n_samples[k] ? min_s[k] : 0, max_s[k], total_s[k]);
    }
    for (int k = 0; k < n_pairs; k++) {
        uint64_t n = n_samples[k] < MAX_SAMPLES ? n_samples[k] : MAX_SAMPLES;
        for (uint64_t i = 0; i < n; i++) {
            fprintf(o, "sample %d %" PRIu32 "\n", k, samples[k][i]);
        }
    }
    if (f) fclose(f);
    if (hist) {
        FILE *h = fopen(hist_path, "w");
        if (h) {
            for (uint64_t i = 0; i < HIST_SLOTS; i++) {
                if (hist[i]) fprintf(h, "0x%" PRIx64 " %" PRIu64 "\n", i * 2, hist[i]);
            }
            fclose(h);
        }
    }
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    (void)info;
    int seen_b = 0, seen_e = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (a[0] == 'b' && a[1] >= '0' && a[1] < '0' + MAX_PAIRS && a[2] == '=') {
            int k = a[1] - '0';
            begin_addr[k] = strtoull(a + 3, NULL, 0) & ~1ULL;
            seen_b |= 1 << k;
        } else if (a[0] == 'e' && a[1] >= '0' && a[1] < '0' + MAX_PAIRS && a[2] == '=') {
            int k = a[1] - '0';
            end_addr[k] = strtoull(a + 3, NULL, 0) & ~1ULL;
            seen_e |= 1 << k;
        } else if (strncmp(a, "hist=", 5) == 0) {
            snprintf(hist_path, sizeof hist_path, "%s", a + 5);
            hist = calloc(HIST_SLOTS, sizeof(uint64_t));
            if (!hist) return -1;
        } else if (strncmp(a, "out=", 4) == 0) {
            snprintf(out_path, sizeof out_path, "%s", a + 4);
        } else {
            fprintf(stderr, "insn_count: unknown argument '%s'\n", a);
            return -1;
        }
    }
    if (seen_b != seen_e) {
        fprintf(stderr, "insn_count: every b<k> needs a matching e<k>\n");
        return -1;
    }
    while (n_pairs < MAX_PAIRS && (seen_b >> n_pairs) & 1) {
        samples[n_pairs] = calloc(MAX_SAMPLES, sizeof(uint32_t));
        if (!samples[n_pairs]) return -1;
        n_pairs++;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, at_plugin_exit, NULL);
    return 0;
}
