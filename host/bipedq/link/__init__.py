"""The host link, in layers that import one way (host/tests/test_link_imports.py): framing and
pacing (pure), port (LinkPort: bytes), session (LinkSession: requests and replies), transfer
(TableTransfer: the table upload and read), client (RobotLink: the robot's requests)."""
