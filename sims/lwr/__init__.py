"""The legged-wheeled robot family (002): plant, drive, tracking, step climbing, the ward."""
