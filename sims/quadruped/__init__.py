"""The quadruped family (000): Solo12 / Go2 plants, force-QP stand and crawl, MPC trot."""
