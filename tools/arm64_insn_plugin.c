/* A QEMU TCG plugin for tools/arm64_insn_count.py: counts the executions of every
 * translated block with an inline add (no callback per block, so the guest runs at
 * near its usual emulated speed), and at exit writes each block's address, execution
 * count and instructions' disassembly to the file named by out=PATH:
 *   B <vaddr hex> <executions>
 *   I <disassembly>            (one line per instruction of that block)
 * Built by arm64_insn_count.py with the host's cc against the few declarations below:
 * the plugin API of QEMU 7.2 (Debian 12's qemu-user ships no qemu-plugin.h), version 1,
 * whose calls used here are unchanged from QEMU 4.2 to 8.x. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb* tb);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void* userdata);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
void qemu_plugin_register_vcpu_tb_exec_inline(struct qemu_plugin_tb* tb, enum qemu_plugin_op op,
                                              void* ptr, uint64_t imm);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void* userdata);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb* tb);
uint64_t qemu_plugin_tb_vaddr(const struct qemu_plugin_tb* tb);
struct qemu_plugin_insn* qemu_plugin_tb_get_insn(const struct qemu_plugin_tb* tb, size_t idx);
char* qemu_plugin_insn_disas(const struct qemu_plugin_insn* insn);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

struct block {
  uint64_t executions; /* first: the inline add's target */
  uint64_t vaddr;
  char* text;          /* the instructions' disassembly, one "I ..." line each */
  struct block* next;
};

static struct block* blocks;
static char out_path[4096];

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb* tb) {
  (void)id;
  struct block* b = calloc(1, sizeof *b);
  size_t n = qemu_plugin_tb_n_insns(tb), len = 0, cap = 256;
  b->vaddr = qemu_plugin_tb_vaddr(tb);
  b->text = malloc(cap);
  b->text[0] = '\0';
  for (size_t i = 0; i < n; ++i) {
    char* d = qemu_plugin_insn_disas(qemu_plugin_tb_get_insn(tb, i));
    size_t need = len + strlen(d) + 4;
    if (need > cap) {
      while (need > cap) cap *= 2;
      b->text = realloc(b->text, cap);
    }
    len += (size_t)sprintf(b->text + len, "I %s\n", d);
    free(d);
  }
  /* One vCPU in user mode; translation runs under QEMU's lock, so no atomics. */
  b->next = blocks;
  blocks = b;
  qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &b->executions, 1);
}

static void on_exit_(qemu_plugin_id_t id, void* userdata) {
  (void)id;
  (void)userdata;
  FILE* f = fopen(out_path, "w");
  if (!f) return;
  for (struct block* b = blocks; b; b = b->next)
    if (b->executions) fprintf(f, "B %llx %llu\n%s", (unsigned long long)b->vaddr,
                               (unsigned long long)b->executions, b->text);
  fclose(f);
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id,
                                                               const qemu_info_t* info,
                                                               int argc, char** argv) {
  (void)info;
  for (int i = 0; i < argc; ++i)
    if (strncmp(argv[i], "out=", 4) == 0) snprintf(out_path, sizeof out_path, "%s", argv[i] + 4);
  if (!out_path[0]) {
    fprintf(stderr, "arm64_insn_plugin: needs out=PATH\n");
    return -1;
  }
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
  qemu_plugin_register_atexit_cb(id, on_exit_, NULL);
  return 0;
}
