// envs/: Bullet world, robot, controller, cameras, Env.
