from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TWO_PLAYER = ROOT / "config" / "two_player.yaml"
THREE_PLAYER_LQ = ROOT / "config" / "three_player_lq.yaml"
ARM = ROOT / "config" / "robot_two_link_arm.yaml"
