"""A user controller for ddwmr-twin: a point b ahead of the axle follows the reference
(feedback linearisation of that point); a PI loop per wheel gives the terminal voltages."""
import math


class MyController:
    def __init__(self, *, params, reference, rate_hz, options):
        self.reference, self.ts, self.u_max = reference, 1.0 / rate_hz, params.supply_voltage_v
        self.b = options.get("lookahead_m", 0.05)         # the point ahead of the axle [m]
        self.k = options.get("k_position_1_s", 4.0)       # its position gain [1/s]
        self.kp, self.ki = options.get("kp_v_s", 4.0), options.get("ki_v", 40.0)  # wheel PI
        self.r, self.w = params.right.wheel_radius_m, params.half_track_m
        self.ke = params.right.ke_vs * params.right.gear_ratio  # back-EMF per wheel rad/s
        self.reset()

    def reset(self):
        self.integral, self.heading, self.nu_ref, self.omega_ref = [0.0, 0.0], (1.0, 0.0), 0, 0

    def update(self, t_s, reading):
        x, y, dx, dy, _, _ = self.reference.sample(t_s)
        if math.hypot(dx, dy) > 1e-6:                     # reference heading, held at rest
            self.heading = (dx / math.hypot(dx, dy), dy / math.hypot(dx, dy))
        c, s = math.cos(reading.theta_rad), math.sin(reading.theta_rad)
        vx = dx + self.k * (x + self.b * self.heading[0] - reading.x_m - self.b * c)
        vy = dy + self.k * (y + self.b * self.heading[1] - reading.y_m - self.b * s)
        self.nu_ref, self.omega_ref = c * vx + s * vy, (-s * vx + c * vy) / self.b
        volts = []
        for i, (sign, speed) in enumerate(((1, reading.wheel_speed_right_rad_s),
                                           (-1, reading.wheel_speed_left_rad_s))):
            target = (self.nu_ref + sign * self.w * self.omega_ref) / self.r     # [rad/s]
            u = self.ke * target + self.kp * (target - speed) + self.ki * self.integral[i]
            if abs(u) < self.u_max:                       # anti-windup: hold when saturated
                self.integral[i] += (target - speed) * self.ts
            volts.append(max(-self.u_max, min(self.u_max, u)))
        return volts[0], volts[1]
