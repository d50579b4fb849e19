<!-- A spot light at a grazing angle: low over the ground (about 7 degrees above it where the
     cone's axis meets the floor), so the ground receives it nearly edge-on (acne without slope
     bias, long shadows whose texels stretch along the light). Boxes, a post and a ball cast
     shadows tens of their heights long. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="55"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="2.5, 5.5, 7.5" target="0.5, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="512"/>
            <integer name="height" value="384"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="-6, 0.9, 0.3" target="1.5, 0, 0" up="0, 1, 0"/>
        </transform>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="24"/>
        <rgb name="intensity" value="80"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="6"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="cube" id="box">
        <transform name="to_world">
            <scale x="0.3" y="0.3" z="0.3"/>
            <rotate y="1" angle="30"/>
            <translate x="-2.5" y="0.3" z="0.6"/>
        </transform>
    </shape>

    <shape type="cube" id="crate">
        <transform name="to_world">
            <scale x="0.25" y="0.2" z="0.4"/>
            <rotate y="1" angle="-15"/>
            <translate x="-1.2" y="0.2" z="-1.0"/>
        </transform>
    </shape>

    <shape type="cube" id="post">
        <transform name="to_world">
            <scale x="0.05" y="0.6" z="0.05"/>
            <translate x="-3.2" y="0.6" z="-0.4"/>
        </transform>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="-0.4" y="0.25" z="1.3"/>
        <float name="radius" value="0.25"/>
    </shape>
</scene>
