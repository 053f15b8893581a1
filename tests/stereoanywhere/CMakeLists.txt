# Tests for model/stereoanywhere.
