/* fw_services.h - the MAVLink microservices a ground station expects (README "Messages"):
 * HEARTBEAT with our modes, SYS_STATUS, AUTOPILOT_VERSION, the parameter protocol over
 * fw_params.c, COMMAND_LONG/COMMAND_INT with exactly one COMMAND_ACK each, SET_MODE and an
 * empty mission. No allocation; every answer is one frame packed into fw_link's buffer. */
#ifndef FW_SERVICES_H
#define FW_SERVICES_H

#include "fw_link.h"

#ifdef __cplusplus
extern "C" {
#endif

/* HEARTBEAT: MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC, custom modes encoded as PX4's
 * (main mode in bits 16-23, sub mode in bits 24-31), system status from fw_core's mode. */
#define FW_CUSTOM_MAIN_AUTO 4U
#define FW_CUSTOM_MAIN_OFFBOARD 6U
#define FW_CUSTOM_SUB_AUTO_LOITER 3U

void fw_services_heartbeat(fw_link *l, fw_link_id to);
void fw_services_sys_status(fw_link *l, fw_link_id to);
/* The accepted state for the ground station: ATTITUDE_QUATERNION and LOCAL_POSITION_NED. */
void fw_services_telemetry(fw_link *l, const fw_state_msg *s, uint64_t now_us);
/* Handles m when it is a microservice message; returns 1 then (addressed to us or not), 0
 * when it is none of them. */
int fw_services_on_frame(fw_link *l, fw_link_id from, const mavlink_message_t *m);

#ifdef __cplusplus
}
#endif

#endif /* FW_SERVICES_H */
