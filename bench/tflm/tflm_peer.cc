/* tflm_peer.cc - the inference of PX4's mc_nn_control with TensorFlow Lite Micro: its model
 * (control_net_tflite, compiled from the module's control_net.cpp), its op resolver
 * (MicroMutableOpResolver<3>: FullyConnected, Relu, Add) and its 10 KiB tensor arena
 * (kTensorArenaSize), as mc_nn_control.cpp sets them up. The module allocates the interpreter
 * with new; here it is constructed in static storage (no heap on the bench's image). */
#include <new>

#include "tensorflow/lite/micro/micro_interpreter.h"
#include "tensorflow/lite/micro/micro_mutable_op_resolver.h"
#include "tflm_peer.h"

extern const unsigned char control_net_tflite[];

namespace
{
using NNControlOpResolver = tflite::MicroMutableOpResolver<3>;
constexpr int kTensorArenaSize = 10 * 1024;

alignas(16) uint8_t tensor_arena[kTensorArenaSize];
alignas(NNControlOpResolver) unsigned char resolver_storage[sizeof(NNControlOpResolver)];
alignas(tflite::MicroInterpreter) unsigned char interpreter_storage[
    sizeof(tflite::MicroInterpreter)];
tflite::MicroInterpreter *interpreter = nullptr;

#ifdef TFLM_PEER_INVOKE_STACK
/* Invoke's own stack, set-up left out (PX4 sets up in task_spawn and invokes on its work queue):
 * the words below this frame painted, Invoke, the deepest word it changed. */
constexpr uint32_t kPaint = 0xa5c3e17bu;
constexpr size_t kPaintWords = 2048u;
constexpr size_t kMarginWords = 16u;  /* paint's own call stays above the painted words */
unsigned invoke_stack = 0u;

__attribute__((noinline)) void paint(volatile uint32_t *lo, volatile uint32_t *hi)
{
    while (lo < hi) {
        *lo++ = kPaint;
    }
}

TfLiteStatus measured_invoke()
{
    uint32_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    volatile uint32_t *top = reinterpret_cast<volatile uint32_t *>(sp & ~3u) - kMarginWords;
    volatile uint32_t *bottom = top - kPaintWords, *word = bottom;
    paint(bottom, top);
    TfLiteStatus status = interpreter->Invoke();
    while (word < top && *word == kPaint) {
        ++word;
    }
    invoke_stack = static_cast<unsigned>(sp - reinterpret_cast<uintptr_t>(word));
    return status;
}
#else
TfLiteStatus measured_invoke()
{
    return interpreter->Invoke();
}
#endif

tflite::MicroInterpreter *set_up()
{
    NNControlOpResolver *resolver = new (resolver_storage) NNControlOpResolver();
    if (resolver->AddFullyConnected() != kTfLiteOk || resolver->AddRelu() != kTfLiteOk ||
        resolver->AddAdd() != kTfLiteOk) {
        return nullptr;
    }
    tflite::MicroInterpreter *made = new (interpreter_storage) tflite::MicroInterpreter(
        tflite::GetModel(control_net_tflite), *resolver, tensor_arena, kTensorArenaSize);
    return made->AllocateTensors() == kTfLiteOk ? made : nullptr;
}
}  // namespace

extern "C" int tflm_peer_infer(const float *obs, float *out)
{
    if (interpreter == nullptr && (interpreter = set_up()) == nullptr) {
        return 1;
    }
    TfLiteTensor *input = interpreter->input(0);
    for (size_t i = 0; i < input->bytes / sizeof(float); ++i) {
        input->data.f[i] = obs[i];
    }
    if (measured_invoke() != kTfLiteOk) {
        return 1;
    }
    const TfLiteTensor *output = interpreter->output(0);
    for (size_t i = 0; i < output->bytes / sizeof(float); ++i) {
        out[i] = output->data.f[i];
    }
    return 0;
}

extern "C" unsigned tflm_peer_arena_used(void)
{
    return interpreter == nullptr ? 0u : static_cast<unsigned>(interpreter->arena_used_bytes());
}

#ifdef TFLM_PEER_INVOKE_STACK
extern "C" unsigned tflm_peer_invoke_stack(void)
{
    return invoke_stack;
}
#endif

/* The C++ runtime the objects reference and the bench's image does not link (PX4's NuttX
 * build has its own): a pure virtual call or a delete never happens here. */
extern "C" void __cxa_pure_virtual(void)
{
    for (;;) {
    }
}
void operator delete(void *) noexcept {}
