"""widowx_bridge: a small TCP server that moves an Interbotix WidowX-250s for
dough_framework's ``actuator=widowx`` (protocol in PROTOCOL.md).

It runs on the ROS side (Python 3.8+; the protocol needs only the standard library),
started with ``python3 -m widowx_bridge`` from this folder's parent.
"""
