# NICOL's real hardware, as `nicol-app config check` and `--backend real` read it.
# Ports are examples: use stable names (/dev/serial/by-id/...) on the robot. Angles in rad, speeds in rad/s.
# motor_rad = direction * joint_rad + offset_rad for every servo; IDs are unique per bus.
# Check a copy with: nicol-app config check robot.yaml
buses:
  right_arm:  # OpenManipulator-P, RS-485
    port: /dev/ttyUSB0
    baud_rate: 1000000
    reply_timeout_s: 0.034  # [s] wait for a status packet
    retries: 2
  left_arm:  # OpenManipulator-P, RS-485
    port: /dev/ttyUSB1
    baud_rate: 1000000
    reply_timeout_s: 0.034  # [s] wait for a status packet
    retries: 2
  right_hand:  # RH8D over its USB adapter: wrist + fingers
    port: /dev/ttyUSB2
    baud_rate: 1000000
    reply_timeout_s: 0.034  # [s] wait for a status packet
    retries: 2
  left_hand:  # RH8D over its USB adapter: wrist + fingers
    port: /dev/ttyUSB3
    baud_rate: 1000000
    reply_timeout_s: 0.034  # [s] wait for a status packet
    retries: 2
  head:  # NICO's head servos
    port: /dev/ttyUSB4
    baud_rate: 1000000
    reply_timeout_s: 0.034  # [s] wait for a status packet
    retries: 2
arms:
  right:
    joints:  # joint1..joint8 in order; 7 and 8 are the RH8D wrist on the hand's bus
      - {name: r_joint1, bus: right_arm, id: 1, model: PH54-200-S500-R, offset_rad: 0.0, direction: 1}
      - {name: r_joint2, bus: right_arm, id: 2, model: PH54-200-S500-R, offset_rad: 0.0, direction: 1}
      - {name: r_joint3, bus: right_arm, id: 3, model: PH54-100-S500-R, offset_rad: 0.0, direction: 1}
      - {name: r_joint4, bus: right_arm, id: 4, model: PH54-100-S500-R, offset_rad: 0.0, direction: 1}
      - {name: r_joint5, bus: right_arm, id: 5, model: PH42-020-S300-R, offset_rad: 0.0, direction: 1}
      - {name: r_joint6, bus: right_arm, id: 6, model: PH42-020-S300-R, offset_rad: 0.0, direction: 1}
      - {name: r_joint7, bus: right_hand, id: 32, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: r_joint8, bus: right_hand, id: 33, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
  left:
    joints:  # joint1..joint8 in order; 7 and 8 are the RH8D wrist on the hand's bus
      - {name: l_joint1, bus: left_arm, id: 1, model: PH54-200-S500-R, offset_rad: 0.0, direction: 1}
      - {name: l_joint2, bus: left_arm, id: 2, model: PH54-200-S500-R, offset_rad: 0.0, direction: 1}
      - {name: l_joint3, bus: left_arm, id: 3, model: PH54-100-S500-R, offset_rad: 0.0, direction: 1}
      - {name: l_joint4, bus: left_arm, id: 4, model: PH54-100-S500-R, offset_rad: 0.0, direction: 1}
      - {name: l_joint5, bus: left_arm, id: 5, model: PH42-020-S300-R, offset_rad: 0.0, direction: 1}
      - {name: l_joint6, bus: left_arm, id: 6, model: PH42-020-S300-R, offset_rad: 0.0, direction: 1}
      - {name: l_joint7, bus: left_hand, id: 42, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: l_joint8, bus: left_hand, id: 43, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
hands:
  right:
    dofs:  # thumb_abduction, thumb_flexion, index, middle, ring_little; -pi open, +pi closed
      - {name: thumb_abduction, bus: right_hand, id: 34, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: thumb_flexion, bus: right_hand, id: 35, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: index, bus: right_hand, id: 36, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: middle, bus: right_hand, id: 37, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: ring_little, bus: right_hand, id: 38, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
    grip_current_ma: 300.0  # [mA] a closing finger stops here
    min_gripping_fingers: 2
    pull_current_rise_ma: 120.0  # [mA] above the grip: someone pulls
    pull_opening_rad: 0.15  # [rad] a held finger dragged open this far: someone pulls
  left:
    dofs:  # thumb_abduction, thumb_flexion, index, middle, ring_little; -pi open, +pi closed
      - {name: thumb_abduction, bus: left_hand, id: 44, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: thumb_flexion, bus: left_hand, id: 45, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: index, bus: left_hand, id: 46, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: middle, bus: left_hand, id: 47, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
      - {name: ring_little, bus: left_hand, id: 48, model: RH8D-actuator, offset_rad: 0.0, direction: 1}
    grip_current_ma: 300.0  # [mA] a closing finger stops here
    min_gripping_fingers: 2
    pull_current_rise_ma: 120.0  # [mA] above the grip: someone pulls
    pull_opening_rad: 0.15  # [rad] a held finger dragged open this far: someone pulls
head:
  joints:  # joint_head_z (yaw), joint_head_y (pitch); NICO's MX-64 servos
    - {name: joint_head_z, bus: head, id: 19, model: MX-64-2.0, offset_rad: 0.0, direction: 1}
    - {name: joint_head_y, bus: head, id: 20, model: MX-64-2.0, offset_rad: 0.0, direction: 1}
cameras: {}
# The eyes: See3CAM CU135 behind fisheye lenses. Each eye's frames are rectified to the pinhole view under
# `rectified` before anything looks at them; the lens is OpenCV's fisheye model at width_px x height_px (pixel
# centres at integers, as cv2.fisheye.calibrate gives it); pose_on_head is the optical frame (x right, y down,
# z ahead) relative to the head link face_link (omit it: where the robot model puts the eye). For example:
# cameras:
#   left_eye:
#     device: /dev/video0
#     width_px: 4096
#     height_px: 2160
#     fps: 15
#     lens: {fx_px: 612.7, fy_px: 612.7, cx_px: 2047.5, cy_px: 1079.5, k1: 0.0, k2: 0.0, k3: 0.0, k4: 0.0}
#     pose_on_head: {translation_m: [0.111, 0.0465, 0.0985], rpy_rad: [-1.5707963, 0.0, -1.5707963]}
#     rectified: {width_px: 640, height_px: 480, horizontal_fov_rad: 2.5}
#   right_eye:
#     device: /dev/video2
#     width_px: 4096
#     height_px: 2160
#     fps: 15
#     lens: {fx_px: 612.7, fy_px: 612.7, cx_px: 2047.5, cy_px: 1079.5, k1: 0.0, k2: 0.0, k3: 0.0, k4: 0.0}
#     # no pose_on_head: where the robot model puts the right eye; no rectified: 640 x 480 over 2.5 rad
face_board_port: null  # null: find the board by its USB manufacturer
speed_caps:
  arm_speed_rad_s: 0.6
  hand_speed_rad_s: 3.0
  head_speed_rad_s: 1.2
workspace:
  table_top_z_m: 0.8  # [m]
  table_margin_m: 0.03  # [m]
  frame_x_min_m: 0.05  # [m]
control:
  period_s: 0.02  # [s] one sync write + sync read per bus
  arrival_tolerance_rad: 0.02
  settle_timeout_s: 2.0  # [s] a joint may lag this long after its setpoint arrived
  finger_settle_timeout_s: 1.0  # [s] a finger may lag this long after its setpoint arrived
  overrun_limit_s: 0.5  # [s] a bus whose reads overrun the control period this long in a row faults
