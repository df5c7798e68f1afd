_target_: methods.linear_kf.LinearKFDetector
name: linear_kf
q_diag: [1.0e-14, 1.0e-8, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-4]
r_diag: [1.0e-10, 4.0e+8, 4.0e+8]
p0_diag: [1.0e-8, 1.0e-4, 1.0e+12, 1.0e+12, 1.0e-4, 1.0e-2]
x_op_m: 0.303
u_op_v: 1.9099
v_smooth_mps: 1.0e-3
