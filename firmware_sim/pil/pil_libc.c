/* pil_libc.c - the five C library routines the PIL image calls (the generated MAVLink code,
 * fw_core/fw_link and the compiler's own struct copies), so the image links without newlib:
 * -nostdlib, libgcc only. Byte loops (newlib's versions are 892 bytes of flash), except that
 * memcpy moves words when both ends are aligned alike (after the bytes up to a word boundary):
 * it takes each step's received bytes out of the UART ring and does the decode and pack copies.
 * Built with -fno-tree-loop-distribute-patterns, or GCC would turn each loop back into a call
 * to itself. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef uint32_t __attribute__((may_alias)) pil_word; /* may alias whatever is copied */

void *memcpy(void *dst, const void *src, size_t n)
{
    unsigned char *d = dst;
    const unsigned char *s = src;
    if ((((uintptr_t)d ^ (uintptr_t)s) & 3U) == 0U) { /* aligned alike: bytes up to a word */
        for (; n != 0U && ((uintptr_t)d & 3U) != 0U; n--) {
            *d++ = *s++;
        }
        for (; n >= 4U; n -= 4U, d += 4, s += 4) {
            *(pil_word *)(void *)d = *(const pil_word *)(const void *)s;
        }
    }
    while (n--) {
        *d++ = *s++;
    }
    return dst;
}

void *memset(void *dst, int c, size_t n)
{
    unsigned char *d = dst;
    while (n--) {
        *d++ = (unsigned char)c;
    }
    return dst;
}

int memcmp(const void *a, const void *b, size_t n)
{
    const unsigned char *p = a, *q = b;
    for (; n != 0; n--, p++, q++) {
        if (*p != *q) {
            return *p - *q;
        }
    }
    return 0;
}

size_t strlen(const char *s)
{
    const char *p = s;
    while (*p != '\0') {
        p++;
    }
    return (size_t)(p - s);
}

/* C semantics: stops after the terminator and pads the rest of dst with zeros. */
char *strncpy(char *dst, const char *src, size_t n)
{
    char *d = dst;
    for (; n != 0 && *src != '\0'; n--) {
        *d++ = *src++;
    }
    while (n--) {
        *d++ = '\0';
    }
    return dst;
}
