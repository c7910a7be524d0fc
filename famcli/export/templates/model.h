/* ${P}_model.h: a famcli familiarity model as dependency-free C99 (written by famcli export c).
 *
${provenance}
 *
 * Use: allocate a work buffer of ${P_UP}_WORK_BYTES(width, height) bytes (aligned as malloc's, or a
 * static array of double) for frames up to width x height pixels; then, per camera frame,
 * ${P}_window_step() gives the heading offset of the best-matching window, exactly as famcli's
 * window strategy (famcli simulate homing --strategy window) computes it. No function here
 * allocates memory; all are reentrant given separate work buffers.
 */
#ifndef ${P_UP}_MODEL_H
#define ${P_UP}_MODEL_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The representation and memory (the values of ${P_UP}_REPRESENTATION and ${P_UP}_MEMORY). */
#define ${P_UP}_RAW 1
#define ${P_UP}_TEXTONS 2
#define ${P_UP}_HSV 3
#define ${P_UP}_EDGES 4
#define ${P_UP}_PERFECT 1
#define ${P_UP}_INFOMAX 2
#define ${P_UP}_REPRESENTATION ${representation_id} /* ${representation_name} */
#define ${P_UP}_MEMORY ${memory_id} /* ${memory_name} */

/* Values of one encoded view. */
#define ${P_UP}_VECTOR_LEN ${vector_len}
${header_defines}
/* The largest frame the functions take (famcli's cap on a frame, famcli.infra.limits): a frame wider or
 * higher than ${P_UP}_MAX_FRAME_SIDE or of more than ${P_UP}_MAX_FRAME_PIXELS pixels returns ${P_UP}_ERR_SIZE,
 * so no size computed from width and height can overflow. */
#define ${P_UP}_MAX_FRAME_PIXELS ${max_frame_pixels}L
#define ${P_UP}_MAX_FRAME_SIDE ${max_frame_side}

/* Bytes of the work buffer for frames up to width x height pixels. */
#define ${P_UP}_WORK_BYTES(width, height) (${work_bytes_expr})

/* Error codes (negative returns). */
#define ${P_UP}_ERR_SIZE (-1)     /* a frame or window smaller than the model needs, not positive, or too large */
#define ${P_UP}_ERR_CHANNELS (-2) /* channels is not 1 (grey) or 3 (RGB); HSV needs 3 */
#define ${P_UP}_ERR_ARGUMENT (-3) /* a NULL pointer, a step below 1, or a field of view outside (0, 180) */

/* One decision of the window strategy. */
typedef struct {
    int window_start;   /* left column of the best window */
    int window_width;   /* its width: the model's stored part (crop) of a frame this wide */
    int n_windows;      /* how many windows were compared */
    double yaw_deg;     /* heading offset to turn by, degrees, counter-clockwise positive */
    double familiarity; /* the best window's familiarity (higher = more familiar) */
} ${P}_decision;

/* Columns [*c0, *c1) of a frame `width` pixels wide that the model stores (its crop). */
int ${P}_crop_bounds(int width, int *c0, int *c1);

/* Encode columns [x0, x0 + window_width) of a frame (rows of width * channels bytes, channels 1 or
 * 3, RGB order) into vector[${P_UP}_VECTOR_LEN], as the model's representation encodes that crop
 * (textons of sampled patches: as the window step encodes that window, with the whole frame's
 * sample pattern -- famcli's encode_windows). */
int ${P}_encode_window(const unsigned char *pixels, int width, int height, int channels, int x0,
                       int window_width, float *vector, void *work);

/* Encode a whole frame (no crop). */
int ${P}_encode(const unsigned char *pixels, int width, int height, int channels, float *vector, void *work);

/* Familiarity of an encoded view (higher = more familiar). */
double ${P}_familiarity(const float *vector);

/* Number of windows ${P}_window_step compares for a frame `width` pixels wide (negative: an error). */
int ${P}_window_count(int width, int step_px);

/* One step of the window strategy: windows as wide as the stored part, every step_px columns placed
 * symmetrically about it; the most familiar wins (ties: the smallest turn, then the leftmost).
 * hfov_deg is the camera's horizontal field of view. candidates, if not NULL, receives the
 * familiarity of every window (${P}_window_count(width, step_px) values, left to right): exact (as
 * ${P}_familiarity) for every window that could be the most familiar; the others as the step's
 * float32 scoring gave them (Infomax: within about 1e-6 of their exact value, relative). */
int ${P}_window_step(const unsigned char *pixels, int width, int height, int channels, double hfov_deg,
                     int step_px, ${P}_decision *decision, double *candidates, void *work);

#ifdef __cplusplus
}
#endif

#endif /* ${P_UP}_MODEL_H */
