/*
 * icount: exact per-region instruction counts for dgcc-fw under QEMU (TCG
 * plugin, API v1 as in QEMU 7.2).
 *
 * Every executed guest instruction bumps one 64-bit counter (inline op, no
 * helper call). A region marker is the Thumb-2 instruction
 *     hint.w #imm8        (encoding F3AF 80xx, a reserved hint: executes as NOP)
 * with imm8 = 0x80 + 2*id     -> region `id` begins
 *      imm8 = 0x80 + 2*id + 1 -> region `id` ends      (id = 0..55)
 * Compilers never emit these hints, and the id sits in the encoding, so the
 * plugin needs no guest registers (API v1 cannot read them). A region's count
 * is the number of instructions executed after its begin marker up to, not
 * including, its end marker (markers of nested regions inside count 1 each).
 *
 * Output (qemu log, i.e. stderr with `-d plugin`), at exit, one line per
 * region that ended at least once:
 *     ICOUNT <id> <calls> <total> <min> <max>
 *     ICOUNT_TOTAL <instructions executed in the whole run>
 * With the argument verbose=on also one line per region end:
 *     IREGION <id> <count>
 *
 * Build: gcc -O2 -shared -fPIC -o libicount.so icount.c
 * Debian ships no qemu-plugin.h, so the few API-v1 declarations used are
 * repeated below (they match QEMU 7.2's include/qemu/qemu-plugin.h); the
 * symbols are exported by the qemu-system-arm binary.
 */
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* ---- subset of qemu-plugin.h (API version 1) ---- */
typedef uint64_t qemu_plugin_id_t;
typedef struct {
    const char *target_name;
    struct { int min; int cur; } version;
    bool system_emulation;
    union { struct { int smp_vcpus; int max_vcpus; } system; };
} qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t, struct qemu_plugin_tb *);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t, void *userdata);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t, qemu_plugin_vcpu_tb_trans_cb_t);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *, qemu_plugin_vcpu_udata_cb_t,
                                            enum qemu_plugin_cb_flags, void *);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *, enum qemu_plugin_op,
                                                void *, uint64_t);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t, qemu_plugin_udata_cb_t, void *);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *, size_t);
const void *qemu_plugin_insn_data(const struct qemu_plugin_insn *);
size_t qemu_plugin_insn_size(const struct qemu_plugin_insn *);
void qemu_plugin_outs(const char *);
__attribute__((visibility("default"))) int qemu_plugin_version = 1;
/* ---- end of qemu-plugin.h subset ---- */

#define MAX_REGIONS 56

static uint64_t insns;               /* executed instructions (single vCPU) */
static uint64_t start[MAX_REGIONS];
static uint64_t calls[MAX_REGIONS], total[MAX_REGIONS], min[MAX_REGIONS], max[MAX_REGIONS];
static bool verbose;

static void on_marker(unsigned int vcpu, void *udata)
{
    (void)vcpu;
    unsigned code = (unsigned)(uintptr_t)udata;
    unsigned id = code >> 1;
    /* Both markers see `insns` at the same point of their own execution
     * (before or after its own +1, whichever order QEMU runs the two), so
     * end - begin - 1 is the count strictly between the two markers. */
    if ((code & 1) == 0) {
        start[id] = insns;
        return;
    }
    uint64_t n = insns - 1 - start[id];
    if (calls[id] == 0 || n < min[id]) min[id] = n;
    if (n > max[id]) max[id] = n;
    calls[id]++;
    total[id] += n;
    if (verbose) {
        char line[64];
        snprintf(line, sizeof line, "IREGION %u %" PRIu64 "\n", id, n);
        qemu_plugin_outs(line);
    }
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &insns, 1);
        if (qemu_plugin_insn_size(insn) != 4) continue;
        const uint8_t *b = qemu_plugin_insn_data(insn);
        /* little-endian halfwords: F3AF then 80xx */
        if (b[0] == 0xAF && b[1] == 0xF3 && b[3] == 0x80 && b[2] >= 0x80) {
            unsigned code = b[2] - 0x80u;
            if ((code >> 1) < MAX_REGIONS)
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_marker, QEMU_PLUGIN_CB_NO_REGS,
                                                       (void *)(uintptr_t)code);
        }
    }
}

static void on_exit(qemu_plugin_id_t id, void *udata)
{
    (void)id; (void)udata;
    char line[128];
    for (unsigned r = 0; r < MAX_REGIONS; r++) {
        if (calls[r] == 0) continue;
        snprintf(line, sizeof line, "ICOUNT %u %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64 "\n",
                 r, calls[r], total[r], min[r], max[r]);
        qemu_plugin_outs(line);
    }
    snprintf(line, sizeof line, "ICOUNT_TOTAL %" PRIu64 "\n", insns);
    qemu_plugin_outs(line);
}

__attribute__((visibility("default")))
int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    if (info->system_emulation && info->system.smp_vcpus != 1) {
        fprintf(stderr, "icount: expects exactly one vCPU\n");
        return -1;
    }
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], "verbose=on") == 0 || strcmp(argv[i], "verbose=true") == 0) {
            verbose = true;
        } else if (strcmp(argv[i], "verbose=off") != 0 && strcmp(argv[i], "verbose=false") != 0) {
            fprintf(stderr, "icount: unknown argument '%s'\n", argv[i]);
            return -1;
        }
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, on_exit, NULL);
    return 0;
}
