"""Thin rospy adapters, one module per node: parameters and topics in, a library call, messages out."""
