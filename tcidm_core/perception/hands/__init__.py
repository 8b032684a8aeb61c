"""Human hands: the MediaPipe hand landmarker and the hand perception pipeline."""
