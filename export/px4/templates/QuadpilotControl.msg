# One control step of the quadpilot policy module (skeleton)
uint64 timestamp
uint32 step
uint8 status
float32[16] px4_state
float32[21] observation
uint8 observation_size
float32[4] output
float32[4] motors
uint32 inference_us
uint32 step_us
