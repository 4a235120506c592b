"""ROS adapters: TF exports (:mod:`lasertherm.ros.tf_export`, pure) and the live ROS 1 node
(:mod:`lasertherm.ros.node`, imported only by ``lasertherm ros1-node``). This package imports no ROS.
"""
