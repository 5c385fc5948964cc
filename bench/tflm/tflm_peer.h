/* tflm_peer.h - mc_nn_control's network run by TensorFlow Lite Micro, as bench/tflm_peer.py
 * calls it through bench/mcu/bench_main.c. */
#ifndef TFLM_PEER_H
#define TFLM_PEER_H

#ifdef __cplusplus
extern "C" {
#endif

/* One Invoke on obs (the model's input width) into out (its output width); the interpreter is
 * set up on the first call (AllocateTensors), as mc_nn_control's InitializeNetwork does. 0 on
 * success. */
int tflm_peer_infer(const float *obs, float *out);
/* interpreter.arena_used_bytes() after set-up, 0 before. */
unsigned tflm_peer_arena_used(void);
/* Built with TFLM_PEER_INVOKE_STACK: the stack bytes the last Invoke used (set-up left out). */
unsigned tflm_peer_invoke_stack(void);

#ifdef __cplusplus
}
#endif

#endif /* TFLM_PEER_H */
