/*
 * pcprof: instructions executed per guest PC (QEMU TCG plugin, API v1 as in
 * QEMU 7.2), for profiling dgcc-fw. At exit prints one line per executed
 * address below 1 MiB:  PC <hex address> <count>
 * With the argument region=N only instructions strictly inside region N
 * (the hint markers of src/meter.rs) are counted.
 * Aggregate with pcprof.py (symbols and inlined frames via addr2line).
 * Build: gcc -O2 -shared -fPIC -o libpcprof.so pcprof.c
 */
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct {
    const char *target_name;
    struct { int min; int cur; } version;
    bool system_emulation;
    union { struct { int smp_vcpus; int max_vcpus; } system; };
} qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t, struct qemu_plugin_tb *);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t, void *userdata);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS };
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *, qemu_plugin_vcpu_udata_cb_t,
                                            enum qemu_plugin_cb_flags, void *);
const void *qemu_plugin_insn_data(const struct qemu_plugin_insn *);
size_t qemu_plugin_insn_size(const struct qemu_plugin_insn *);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t, qemu_plugin_vcpu_tb_trans_cb_t);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *, enum qemu_plugin_op,
                                                void *, uint64_t);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t, qemu_plugin_udata_cb_t, void *);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *, size_t);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *);
void qemu_plugin_outs(const char *);
__attribute__((visibility("default"))) int qemu_plugin_version = 1;

#define SPAN (1u << 20)
static uint64_t *counts; /* per halfword address */
static uint64_t other;
static int region = -1; /* -1: count everything */
static bool active;

static void on_marker(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    unsigned code = (unsigned)(uintptr_t)udata;
    if ((int)(code >> 1) == region) active = (code & 1) == 0;
}

static void on_insn(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    if (active) counts[(uintptr_t)udata >> 1]++;
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        if (region < 0) {
            uint64_t *slot = pc < SPAN ? &counts[pc >> 1] : &other;
            qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, slot, 1);
            continue;
        }
        if (qemu_plugin_insn_size(insn) == 4) {
            const uint8_t *b = qemu_plugin_insn_data(insn);
            if (b[0] == 0xAF && b[1] == 0xF3 && b[3] == 0x80 && b[2] >= 0x80) {
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_marker, QEMU_PLUGIN_CB_NO_REGS,
                                                       (void *)(uintptr_t)(b[2] - 0x80u));
                continue;
            }
        }
        if (pc < SPAN)
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_insn, QEMU_PLUGIN_CB_NO_REGS,
                                                   (void *)(uintptr_t)pc);
    }
}

static void at_exit_cb(qemu_plugin_id_t id, void *udata)
{
    (void)id; (void)udata;
    char line[64];
    for (uint32_t i = 0; i < SPAN / 2; i++) {
        if (!counts[i]) continue;
        snprintf(line, sizeof line, "PC %x %" PRIu64 "\n", i << 1, counts[i]);
        qemu_plugin_outs(line);
    }
    snprintf(line, sizeof line, "PC_OTHER %" PRIu64 "\n", other);
    qemu_plugin_outs(line);
}

__attribute__((visibility("default")))
int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    (void)info;
    for (int i = 0; i < argc; i++)
        if (sscanf(argv[i], "region=%d", &region) != 1) return -1;
    counts = calloc(SPAN / 2, sizeof *counts);
    if (!counts) return -1;
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit_cb, NULL);
    return 0;
}
