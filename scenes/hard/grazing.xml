<!-- Hard case: grazing light. A lone plane (nothing can shadow it, so every
     shadowed pixel is a lie) lit 85, 88, 89 and 89.9 degrees from its normal by
     directional lights 0-3, 89 degrees by spot light 4 and about 89.5 degrees by
     point light 5 (30 units away, so the angle varies a little across the plane).
     Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="100"/>
        <transform name="to_world">
            <lookat origin="5.5, 4.5, 6.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="directional" id="sun_85">
        <vector name="direction" value="-0.862729916, -0.0871557427, -0.498097349"/>
    </emitter>
    <emitter type="directional" id="sun_88">
        <vector name="direction" value="-0.865497845, -0.0348994967, -0.499695414"/>
    </emitter>
    <emitter type="directional" id="sun_89">
        <vector name="direction" value="-0.865893504, -0.0174524064, -0.499923848"/>
    </emitter>
    <emitter type="directional" id="sun_89_9">
        <vector name="direction" value="-0.866024085, -0.00174532837, -0.499999238"/>
    </emitter>
    <emitter type="spot" id="spot_89">
        <float name="cutoff_angle" value="10"/>
        <transform name="to_world">
            <lookat origin="25.9768051, 0.523572193, 14.9977154" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>
    <emitter type="point" id="point_89_5">
        <point name="position" value="25.9797728, 0.261796065, 14.9994288"/>
    </emitter>

    <shape type="rectangle" id="plane">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>
</scene>
