_target_: methods.ekf.EKFDetector
