/* C interface of the sentencepiece shim (libllanim_spm_shim.so).
 *
 * Debian's libsentencepiece carries its own protobuf-lite and exports those symbols; LibTorch
 * pulls in a different libprotobuf, and linking both into one program crashes during static
 * initialisation (docs/platform.md). This shared library links only sentencepiece, exposes plain C
 * functions, and is loaded at run time by core/llm/tokenizer.cpp with
 * dlopen(RTLD_NOW | RTLD_LOCAL | RTLD_DEEPBIND), so its protobuf never meets LibTorch's.
 *
 * Conventions: functions returning int return -1 on failure and leave a message for
 * llanim_spm_last_error() (per thread). Output buffers are caller-owned; a function that fills
 * a buffer returns the size it needs, which may exceed `cap` (then call again, larger).
 */
#ifndef LLANIM_SPM_SHIM_H
#define LLANIM_SPM_SHIM_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Bumped whenever a signature below changes; the loader refuses a shim of another version. */
#define LLANIM_SPM_SHIM_ABI 1

int llanim_spm_abi(void);
const char* llanim_spm_last_error(void);

/* Loads a sentencepiece model file; NULL on failure. */
void* llanim_spm_load(const char* path);
void llanim_spm_free(void* handle);

int llanim_spm_vocab_size(void* handle);
/* out[0..3] = unk, bos, eos, pad ids (-1 when the model has none). */
int llanim_spm_special_ids(void* handle, int out[4]);
/* Piece text of `id` (UTF-8, "\xe2\x96\x81" for the word-boundary mark); returns its length. */
int llanim_spm_id_to_piece(void* handle, int id, char* buf, int cap);
/* Bit flags of a piece: 1 unknown, 2 control, 4 unused, 8 byte-fallback. -1 for a bad id. */
int llanim_spm_piece_flags(void* handle, int id);

/* Encodes `len` bytes of UTF-8 text without BOS/EOS. For piece i: ids[i], and the byte span
 * [begins[i], ends[i]) of the input it came from (its surface; empty for the continuation bytes
 * of a byte-fallback character). Returns the number of pieces. */
int llanim_spm_encode(void* handle, const char* text, size_t len, int* ids, int* begins, int* ends, int cap);

/* Decodes ids to UTF-8 text in buf; returns the text's length in bytes. */
long llanim_spm_decode(void* handle, const int* ids, int n, char* buf, long cap);

/* Trains a model; `args` as for spm_train ("--input=... --model_prefix=... --vocab_size=..."). */
int llanim_spm_train(const char* args);

#ifdef __cplusplus
}
#endif

#endif /* LLANIM_SPM_SHIM_H */
