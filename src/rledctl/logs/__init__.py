"""Logs of joint motion: what an arm (real or simulated) recorded, read from CSV, saved
results and ROS 2 bags, conditioned, in one validated form
(:class:`~rledctl.logs.joint_log.JointLog`)."""
