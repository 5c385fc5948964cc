/* pil_config.h - the image's configuration block: written into RAM by the host before the
 * board starts (qemu -device loader,file=BLOCK,addr=..., see pil_link.py), the way a board
 * keeps its parameters in flash. The address is pil_config_block in pil.ld: the last 64 bytes
 * of RAM, outside every section, so neither the ELF loader nor the start-up code touches it.
 * Little-endian, 44 bytes; the firmware checks every field and refuses to fly on a bad one. */
#ifndef PIL_CONFIG_H
#define PIL_CONFIG_H

#include <stdint.h>

#include "fw_args.h"

#define PIL_CONFIG_MAGIC 0x4C495051u /* "QPIL" */

typedef struct {
    uint32_t magic;               /* PIL_CONFIG_MAGIC: the host wrote a block */
    uint32_t failsafe_ms;         /* 1 .. 60000 */
    uint32_t test_overflow_after; /* the fault-test build only (pil_main.c); 0: never */
    uint8_t sysid;                /* 1 .. 255 */
    uint8_t signing;              /* 1: sign and require signatures with signing_key */
    uint8_t reserved[2];          /* 0 */
    uint8_t signing_key[FW_SIGNING_KEY_LEN];
} pil_config;

#endif /* PIL_CONFIG_H */
