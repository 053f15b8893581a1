# Tests for model/depth_anything_v2.
