"""The arm as configuration: its description (DH YAML or URDF plus the tool), where the wrist
sensor sits, and the hole-pose error the robot believes through."""
