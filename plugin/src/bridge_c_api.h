// Plain C interface of the Python bridge (liblmsa_pybridge / python_bridge.cpp).
//
// The MeshLab GUI variant loads the bridge with dlmopen(LM_ID_NEWLM): Python, numpy and
// pymeshlab (which lazyrig uses, with its own double-precision libmeshlab-common.so and Qt)
// then live in a separate link-map namespace, apart from the GUI's single-precision
// libmeshlab-common.so that has the same soname. Each namespace has its own C/C++ runtime,
// so nothing allocated on one side is freed on the other: inputs are borrowed, outputs stay
// owned by the bridge until lmsa_bridge_release().
#ifndef LMSA_BRIDGE_C_API_H
#define LMSA_BRIDGE_C_API_H
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lmsa_layer {
	const char* name;
	const double* vertices; int64_t n_vertices;          /* n*3 */
	const int32_t* faces; int64_t n_faces;               /* m*3 */
	const int32_t* edges; int64_t n_edges;               /* k*2 */
	int32_t n_attributes;
	const char* const* attribute_names;
	const double* const* attribute_values;               /* each n */
	const double* quality;                               /* n, or NULL */
	const double* colors;                                /* n*4, or NULL */
	const char* source_path;                             /* or NULL */
	int32_t replace;                                     /* results: layer index, or -1 */
} lmsa_layer;

enum { LMSA_PARAM_BOOL = 0, LMSA_PARAM_INT = 1, LMSA_PARAM_FLOAT = 2, LMSA_PARAM_STRING = 3 };

typedef struct lmsa_param {
	const char* name;
	int32_t kind;
	int64_t i;       /* bool and int */
	double f;
	const char* s;
} lmsa_param;

typedef struct lmsa_result {
	int32_t ok;                 /* 1 success, 0 failure (see error) */
	const char* error;
	const char* log;
	int32_t current;            /* -1 = leave the current layer */
	int32_t n_layers;
	const lmsa_layer* layers;
	const char* text;           /* lmsa_bridge_registry_json: the table */
	void* owner;                /* the bridge's bookkeeping; do not touch */
} lmsa_result;

/* Runs the filter; never throws. Release the result with lmsa_bridge_release. */
const lmsa_result* lmsa_bridge_apply(const char* filter_name, const lmsa_layer* layers, int32_t n_layers,
		int32_t current, const lmsa_param* params, int32_t n_params);
/* The Python registry's filter table as JSON in result->text (ok=0 on failure). */
const lmsa_result* lmsa_bridge_registry_json(void);
void lmsa_bridge_release(const lmsa_result* result);

typedef const lmsa_result* (*lmsa_bridge_apply_fn)(const char*, const lmsa_layer*, int32_t, int32_t,
		const lmsa_param*, int32_t);
typedef const lmsa_result* (*lmsa_bridge_registry_json_fn)(void);
typedef void (*lmsa_bridge_release_fn)(const lmsa_result*);

#ifdef __cplusplus
}
#endif
#endif
