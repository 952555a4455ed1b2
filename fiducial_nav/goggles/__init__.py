"""The Goggles software API (Tweddle 2010, section 2.3.3): Optics (two cameras at a fixed
rate), SPHERES (a simulated satellite over a framed byte link) and Network (TCP image frames to a
ground station), and the user-code loop that ties them together (Algorithm 1)."""
