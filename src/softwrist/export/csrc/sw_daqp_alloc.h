/* Routes DAQP's heap calls to the arena of the sw_qp_t being set up (sw_qp.c). Forced into
 * DAQP's files with -include by the build; DAQP allocates only in sw_qp_setup. */
#ifndef SW_DAQP_ALLOC_H
#define SW_DAQP_ALLOC_H
#include <stdlib.h>
void *sw_daqp_malloc(size_t n);
void *sw_daqp_calloc(size_t n, size_t size);
void sw_daqp_free(void *p);
#define malloc(n) sw_daqp_malloc(n)
#define calloc(n, s) sw_daqp_calloc(n, s)
#define free(p) sw_daqp_free(p)
#endif
